//! The dashboard at `/` (docs/service.md §4): one static page, its script and its style sheet,
//! embedded in the binary. The page holds no data: its script reads the JSON API like any
//! client, so the same tokens guard it, and it sends the client token it asks for as a bearer
//! token (kept in the tab's session storage, never in a URL).

use axum::http::header;
use axum::response::{IntoResponse, Response};

/// The page's content security policy: its own script, style and API only; plots are shown
/// from `blob:` URLs the script makes of the SVGs it fetched with the token.
const POLICY: &str = "default-src 'none'; script-src 'self'; style-src 'self'; \
                      img-src 'self' blob:; connect-src 'self'; form-action 'none'; \
                      frame-ancestors 'none'; base-uri 'none'";

fn asset(content_type: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CONTENT_SECURITY_POLICY, POLICY),
            (header::CACHE_CONTROL, "no-cache"),
            (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        ],
        body,
    )
        .into_response()
}

/// `GET /`: the dashboard's page.
pub async fn page() -> Response {
    asset(
        "text/html; charset=utf-8",
        include_str!("dashboard/index.html"),
    )
}

/// `GET /dashboard/app.js`: the page's script.
pub async fn script() -> Response {
    asset(
        "text/javascript; charset=utf-8",
        include_str!("dashboard/app.js"),
    )
}

/// `GET /dashboard/style.css`: the page's style sheet.
pub async fn style() -> Response {
    asset(
        "text/css; charset=utf-8",
        include_str!("dashboard/style.css"),
    )
}
