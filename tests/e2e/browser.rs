//! The dashboard in a real browser: headless Chromium driven through chromedriver's WebDriver
//! HTTP API (plain JSON over HTTP, no WebDriver crate), against the real server guarded by
//! tokens with a real worker. It checks what a person would: the page asks for the token, lists
//! the studies, shows progress moving, shows a finished sweep's plots and a study's result
//! tables, and shows a bad submission's error beside its field; with more workers than a page,
//! it shows one page and loads the next on request, and it offers each export choice with the
//! size its `HEAD` estimates. Screenshots go to
//! `<target>/<profile>/browser/` (and to `$VBI_SCREENSHOT_DIR` when set).

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use vbi_tests::{binaries, free_port, ishigami, request, Api, Server, Worker};

const CLIENT: &str = "browser-client-secret";
const WORKER: &str = "browser-worker-secret";

/// WebDriver's name of the key under which an element reference is given.
const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";

/// A chromedriver process and one headless Chromium session in it.
struct Browser {
    driver: Child,
    base: String,
    session: String,
}

impl Browser {
    /// Starts chromedriver on a free port and opens a headless session, or `None` when
    /// chromedriver or Chromium is not installed.
    fn start() -> Option<Browser> {
        let chromium = ["chromium", "chromium-browser", "google-chrome"]
            .into_iter()
            .find_map(which)?;
        let driver_path = which("chromedriver")?;
        let port = free_port();
        let driver = Command::new(driver_path)
            .arg(format!("--port={port}"))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawning chromedriver");
        let base = format!("http://127.0.0.1:{port}");
        let mut browser = Browser {
            driver,
            base,
            session: String::new(),
        };
        let ready = Instant::now();
        while call("GET", &format!("{}/status", browser.base), None)
            .get("value")
            .and_then(|v| v.get("ready"))
            != Some(&Value::Bool(true))
        {
            assert!(
                ready.elapsed() < Duration::from_secs(30),
                "chromedriver did not start"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        let args = [
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-dev-shm-usage",
            "--window-size=1280,1100",
            "--hide-scrollbars",
        ];
        let created = call(
            "POST",
            &format!("{}/session", browser.base),
            Some(json!({"capabilities": {"alwaysMatch": {
                "browserName": "chrome",
                "goog:chromeOptions": {"binary": chromium, "args": args}
            }}})),
        );
        browser.session = created["value"]["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no WebDriver session: {created}"))
            .to_string();
        Some(browser)
    }

    /// A WebDriver command of this session; panics on a WebDriver error.
    fn command(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let url = format!("{}/session/{}{path}", self.base, self.session);
        let answer = call(method, &url, body);
        if let Some(error) = answer["value"].get("error") {
            panic!(
                "WebDriver {method} {path}: {error}: {}",
                answer["value"]["message"]
            );
        }
        answer["value"].clone()
    }

    fn goto(&self, url: &str) {
        self.command("POST", "/url", Some(json!({ "url": url })));
    }

    /// Runs `script` (a function body) in the page and returns what it returns.
    fn eval(&self, script: &str) -> Value {
        self.command(
            "POST",
            "/execute/sync",
            Some(json!({"script": script, "args": []})),
        )
    }

    /// Polls `script` every 100 ms until it returns something truthy (not null, false, 0 or
    /// ""), and returns that; panics after `timeout`, with `what` and the page's text.
    fn wait_for(&self, what: &str, timeout: Duration, script: &str) -> Value {
        let start = Instant::now();
        loop {
            let v = self.eval(script);
            let truthy = match &v {
                Value::Null | Value::Bool(false) => false,
                Value::Number(n) => n.as_f64() != Some(0.0),
                Value::String(s) => !s.is_empty(),
                _ => true,
            };
            if truthy {
                return v;
            }
            if start.elapsed() > timeout {
                let text = self.eval("return document.body.innerText");
                panic!("{what}: not seen within {timeout:?}; the page shows:\n{text}");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The element `css` selects (panics when none does).
    fn element(&self, css: &str) -> String {
        let found = self.command(
            "POST",
            "/element",
            Some(json!({"using": "css selector", "value": css})),
        );
        found[ELEMENT]
            .as_str()
            .unwrap_or_else(|| panic!("no element {css}: {found}"))
            .to_string()
    }

    /// Types `text` into the element `css` selects, as a person's keystrokes.
    fn type_into(&self, css: &str, text: &str) {
        let id = self.element(css);
        self.command(
            "POST",
            &format!("/element/{id}/value"),
            Some(json!({ "text": text })),
        );
    }

    /// Clicks the element `css` selects. The page redraws its tables every refresh, so an
    /// element found may be replaced before the click lands: it is found again then.
    fn click(&self, css: &str) {
        for _ in 0..20 {
            let id = self.element(css);
            let url = format!("{}/session/{}/element/{id}/click", self.base, self.session);
            let answer = call("POST", &url, Some(json!({})));
            match answer["value"].get("error").and_then(Value::as_str) {
                None => return,
                Some("stale element reference") => std::thread::sleep(Duration::from_millis(50)),
                Some(error) => panic!("WebDriver click {css}: {error}: {}", answer["value"]),
            }
        }
        panic!("{css}: still replaced after 20 tries to click it");
    }

    /// Saves a PNG screenshot of the window as `name` in every directory of `dirs`.
    fn screenshot(&self, name: &str, dirs: &[PathBuf]) {
        let png = base64_decode(self.command("GET", "/screenshot", None).as_str().unwrap());
        assert_eq!(&png[1..4], b"PNG", "a PNG screenshot");
        for dir in dirs {
            std::fs::create_dir_all(dir).expect("screenshot directory");
            std::fs::write(dir.join(name), &png).expect("writing the screenshot");
            eprintln!("screenshot: {}", dir.join(name).display());
        }
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let url = format!("{}/session/{}", self.base, self.session);
            let _ = call("DELETE", &url, None);
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

/// The path of the program `name` on `PATH`.
fn which(name: &str) -> Option<String> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| p.is_file())
        .map(|p| p.display().to_string())
}

/// One WebDriver HTTP call; its JSON answer, error statuses included.
fn call(method: &str, url: &str, body: Option<Value>) -> Value {
    let request = ureq::request(method, url).timeout(Duration::from_secs(60));
    let outcome = match body {
        Some(b) => request.send_json(b),
        None => request.call(),
    };
    match outcome {
        Ok(r) | Err(ureq::Error::Status(_, r)) => r.into_json().unwrap_or(Value::Null),
        Err(_) => Value::Null,
    }
}

/// Standard base64 (RFC 4648, with padding), as WebDriver sends screenshots.
fn base64_decode(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let bytes: Vec<u8> = text.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
    let mut out = Vec::with_capacity(bytes.len() / 4 * 3);
    for chunk in bytes.chunks(4) {
        let digits: Vec<u32> = chunk
            .iter()
            .take_while(|c| **c != b'=')
            .map(|c| u32::from(value(*c)))
            .collect();
        let n = digits.iter().fold(0u32, |acc, d| (acc << 6) | d) << (6 * (4 - digits.len()));
        let take = digits.len().saturating_sub(1);
        out.extend_from_slice(&n.to_be_bytes()[1..1 + take]);
    }
    out
}

/// A small speed sweep (8 speeds x 3 bridges, smooth road): seconds of work, with plots.
fn small_sweep() -> Value {
    let mut sweep: Value =
        serde_json::from_str(include_str!("../../examples/paper-fig5.json")).unwrap();
    sweep["name"] = json!("browser sweep");
    sweep["model"]["speed"] = json!({"min": 14.0, "max": 28.0, "count": 8});
    sweep["model"]["bridge_frequency"] = json!({"min_hz": 2.0, "max_hz": 4.0, "count": 3});
    sweep
}

/// Where the screenshots go: beside the binaries under test, and `$VBI_SCREENSHOT_DIR`.
fn screenshot_dirs() -> Vec<PathBuf> {
    let mut dirs = vec![binaries()
        .server
        .parent()
        .map(Path::to_path_buf)
        .expect("target/<profile>")
        .join("browser")];
    if let Some(dir) = std::env::var_os("VBI_SCREENSHOT_DIR") {
        dirs.push(PathBuf::from(dir));
    }
    dirs
}

#[test]
fn the_dashboard_lists_watches_shows_plots_and_field_errors_in_chromium() {
    let Some(browser) = Browser::start() else {
        vbi_tests::skip(
            "dashboard in chromium",
            "chromium or chromedriver is not installed (apt-get install chromium \
             chromium-driver; .ci/test installs them)",
        );
        return;
    };
    let dirs = screenshot_dirs();
    let server = Server::start(&[
        "--local-workers",
        "0",
        "--client-token",
        CLIENT,
        "--worker-token",
        WORKER,
    ]);
    let wait = Duration::from_secs(60);
    let submit = |definition: &Value| {
        let reply = server.post("/v1/studies", &definition.to_string(), Some(CLIENT));
        assert_eq!(reply.status, 201, "{}", reply.body);
        reply.json()["id"].as_str().unwrap().to_string()
    };
    let ishigami_id = submit(&ishigami("browser ishigami", 1024, 4));
    let sweep_id = submit(&small_sweep());
    let cancel_id = submit(&ishigami("browser cancel", 4096, 8));

    // The page asks for the token (the API answers 401 without it), then lists both studies,
    // waiting at 0 % with no worker yet.
    browser.goto(&format!("{}/", server.url));
    browser.wait_for(
        "the token panel",
        wait,
        "return !document.getElementById('token-panel').hidden",
    );
    browser.type_into("#token-input", CLIENT);
    browser.click("#token-save");
    let row = |id: &str| format!("document.querySelector('#studies tr[data-study-id=\"{id}\"]')");
    for id in [&ishigami_id, &sweep_id, &cancel_id] {
        browser.wait_for(
            "the study in the list",
            wait,
            &format!("return {}", row(id)),
        );
    }
    let names = browser.eval(
        "return [...document.querySelectorAll('#studies .study-link')].map(a => a.textContent)",
    );
    assert_eq!(
        names,
        json!(["browser cancel", "browser sweep", "browser ishigami"]),
        "newest first"
    );
    let percent = |id: &str| {
        browser.eval(&format!(
            "const r = {}; return r ? parseFloat(r.querySelector('.percent').textContent) : null",
            row(id)
        ))
    };
    assert_eq!(percent(&ishigami_id).as_f64(), Some(0.0));

    // One study is cancelled from its page (a POST from the page, with the token, through the
    // server's origin checks) before any worker runs it.
    browser.click(&format!(
        "#studies tr[data-study-id=\"{cancel_id}\"] .study-link"
    ));
    browser.wait_for(
        "the study's page",
        wait,
        "return document.getElementById('study-name').textContent === 'browser cancel' && \
         !document.getElementById('cancel').disabled",
    );
    browser.click("#cancel");
    browser.wait_for(
        "the study cancelled",
        wait,
        "const s = document.querySelector('#study-state .state'); \
         return s && s.dataset.state === 'cancelled'",
    );
    browser.click("#nav-studies");

    // A worker starts: the page's progress moves, unprompted, up to 100 % and `succeeded`.
    let _worker = Worker::start(&server.url, &["--token", WORKER]);
    for id in [&ishigami_id, &sweep_id] {
        browser.wait_for(
            "the study finished in the list",
            Duration::from_secs(300),
            &format!(
                "const r = {}; return r && r.dataset.state === 'succeeded' && \
                 r.querySelector('.percent').textContent.startsWith('100.0')",
                row(id)
            ),
        );
    }
    assert!(
        !server.log().contains(CLIENT),
        "the token never reaches the log"
    );
    let urls = browser.eval("return performance.getEntriesByType('resource').map(e => e.name)");
    assert!(
        urls.as_array().is_some_and(|u| u.len() > 3),
        "the page's requests: {urls}"
    );
    assert!(!urls.to_string().contains(CLIENT), "nor a URL: {urls}");
    browser.screenshot("dashboard.png", &dirs);

    // The sweep's page: its plots, loaded as pictures, and its critical-ratio table.
    browser.click(&format!(
        "#studies tr[data-study-id=\"{sweep_id}\"] .study-link"
    ));
    let plots = browser.wait_for(
        "the sweep's plots",
        wait,
        "const i = [...document.querySelectorAll('#plots img')]; \
         return i.length && i.every(x => x.complete && x.naturalWidth > 0) ? \
         i.map(x => x.dataset.plot) : null",
    );
    let listed = request(
        "GET",
        &format!("{}/v1/studies/{sweep_id}/plots", server.url),
        None,
        Some(CLIENT),
        &[],
    );
    let expected: Vec<String> = listed.json()["plots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap().to_string())
        .collect();
    assert!(!expected.is_empty());
    assert_eq!(plots, json!(expected), "every listed plot is shown");
    assert_eq!(
        browser.eval("return document.getElementById('study-name').textContent"),
        json!("browser sweep")
    );
    browser.wait_for(
        "the definition",
        wait,
        "return document.getElementById('definition').textContent.includes('speed_sweep')",
    );
    // The critical ratios in engineering units, from the committed Fig. 5 sweep (this small
    // sweep has too few bridges for a ridge): v_c = FR_c omega_b L / pi on the ridge's bridges
    // (m/s), against the sweep's own speeds and omega_s (paper eq. 17).
    let results: Value =
        serde_json::from_str(include_str!("../../examples/results/paper-fig5.json")).unwrap();
    let shown = browser.eval(&format!(
        "const t = sweepTables({results}).find(n => n.tagName === 'TABLE'); \
         return [t.querySelector('td[data-speeds]').textContent, t.tHead.textContent]"
    ));
    let first = &results["outputs"]["dif_displacement"]["critical_ratios"][0];
    let l_over_pi =
        results["speeds"][1].as_f64().unwrap() / results["omega_s"][1].as_f64().unwrap();
    let slope = first["slope"].as_f64().unwrap();
    let speeds: Vec<f64> = shown[0]
        .as_str()
        .unwrap()
        .split(" – ")
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(speeds.len(), 2, "{shown}");
    for (end, v) in speeds.iter().enumerate() {
        let expected = slope * first["omega_b_range"][end].as_f64().unwrap() * l_over_pi;
        assert!((v / expected - 1.0).abs() < 5e-3, "{v} vs {expected}");
    }
    assert!(
        shown[1]
            .as_str()
            .unwrap()
            .contains("Critical speeds v_c (m/s), L = 40 m"),
        "{shown}"
    );
    browser.screenshot("study-sweep.png", &dirs);

    // The Ishigami study's page: one row of indices per input, the download buttons there.
    browser.goto(&format!("{}/#/study/{ishigami_id}", server.url));
    let rows = browser.wait_for(
        "the indices table",
        wait,
        "const t = document.querySelector('table.indices tbody'); \
         return t ? [...t.rows].map(r => r.cells[0].textContent) : null",
    );
    assert_eq!(rows, json!(["x1", "x2", "x3"]));
    // Documents built by hand through the same rendering: a study of variants whose groups
    // carry the within-set intervals and the spread, and warnings of every source; then one
    // without the new keys, whose columns stay as they were.
    let group = |within: bool| {
        let mut g =
            json!({"name": "speed", "S1": 0.5, "S1_conf": 0.05, "ST": 0.6, "ST_conf": 0.06});
        if within {
            g["S1_conf_within"] = json!(0.01);
            g["ST_conf_within"] = json!(0.02);
            g["S1_spread"] = json!({"min": 0.4, "q1": 0.45, "median": 0.5, "q3": 0.55, "max": 0.6});
            g["ST_spread"] = json!({"min": 0.5, "q1": 0.55, "median": 0.6, "q3": 0.65, "max": 0.7});
        }
        g
    };
    let variant = |value: &str, within: bool| {
        json!({"field": "road.class", "value": value, "results": {"conf_level": 0.95,
            "outputs": {"dif_strain": {"groups": [group(within)]}},
            "warnings": [format!("few roads in {value}")]}})
    };
    let document = json!({"name": "v", "outputs": {},
        "variants": [variant("A", true), variant("B", false)],
        "convergence": {"status": "checked", "warnings": [{"advice": "set modes to 10"}]}});
    let shown = browser.eval(&format!(
        "const r = {document}; \
         return {{tables: resultTables(r).filter(n => n.tagName === 'TABLE').map(t => \
           [t.dataset.variant, [...t.tHead.rows[0].cells].map(c => c.textContent), \
            [...t.tBodies[0].rows[0].cells].map(c => c.textContent)]), \
           warnings: resultWarnings(r).flatMap(u => [...u.children].map(li => li.textContent))}}"
    ));
    assert_eq!(
        shown["tables"],
        json!([
            [
                "road.class=A",
                [
                    "Group",
                    "S1",
                    "± S1 (over roads)",
                    "ST",
                    "± ST (over roads)",
                    "± S1 (within a road)",
                    "± ST (within a road)",
                    "S1 over phase sets (min … max)",
                    "ST over phase sets (min … max)"
                ],
                [
                    "speed",
                    "0.500",
                    "0.050",
                    "0.600",
                    "0.060",
                    "0.010",
                    "0.020",
                    "0.400 … 0.600",
                    "0.500 … 0.700"
                ]
            ],
            [
                "road.class=B",
                ["Group", "S1", "± S1", "ST", "± ST"],
                ["speed", "0.500", "0.050", "0.600", "0.060"]
            ]
        ])
    );
    assert_eq!(
        shown["warnings"],
        json!([
            "convergence: set modes to 10",
            "road.class = A: few roads in A",
            "road.class = B: few roads in B"
        ])
    );
    assert_eq!(
        browser.eval("return document.getElementById('cancel').disabled"),
        json!(true),
        "a finished study cannot be cancelled"
    );

    // A target study's page says where it stopped, its widest named index's half-width and
    // nothing projected once met: the numbers of its status document.
    let target_id = submit(
        &json!({"name": "browser target", "model": {"kind": "ishigami"},
        "samples": 32, "phase_sets": 2, "sampler": "random", "seed": 3, "resamples": 20,
        "target": {"half_width": 0.08, "checkpoint_every": 2, "max_phase_sets": 40}}),
    );
    let status = || {
        let url = format!("{}/v1/studies/{target_id}", server.url);
        request("GET", &url, None, Some(CLIENT), &[]).json()
    };
    vbi_tests::wait_until(Duration::from_secs(120), || {
        status()["state"] == "succeeded"
    });
    let target = status()["target"].clone();
    assert_eq!(target["state"], "target_met", "{target}");
    let widest = target["indices"]
        .as_array()
        .unwrap()
        .iter()
        .max_by(|a, b| {
            a["half_width"]
                .as_f64()
                .partial_cmp(&b["half_width"].as_f64())
                .unwrap()
        })
        .unwrap();
    browser.goto(&format!("{}/#/study/{target_id}", server.url));
    let line = browser.wait_for(
        "the target's line",
        wait,
        "const t = document.getElementById('study-target').textContent; return t || null",
    );
    let expected = format!(
        "Target ±0.08: met at {} phase sets · widest {} of {} ({}) {:.3} ± {:.3}",
        target["phase_sets"],
        widest["index"].as_str().unwrap(),
        widest["group"].as_str().unwrap(),
        widest["output"].as_str().unwrap(),
        widest["value"].as_f64().unwrap(),
        widest["half_width"].as_f64().unwrap()
    );
    assert_eq!(line, json!(expected));

    // A bad submission: the server's error is shown beside the field it names.
    browser.goto(&format!("{}/#/submit", server.url));
    let mut bad = ishigami("bad", 64, 1);
    bad["samples"] = json!(-3);
    browser.wait_for(
        "the submit form",
        wait,
        "return !document.getElementById('view-submit').hidden",
    );
    browser.eval(&format!(
        "document.getElementById('document').value = {}; return true",
        serde_json::to_string(&serde_json::to_string_pretty(&bad).unwrap()).unwrap()
    ));
    browser.click("#submit");
    let message = browser.wait_for(
        "the field error beside `samples`",
        wait,
        "const c = document.querySelector('td.field-error[data-field=\"samples\"]'); \
         return c ? c.textContent : null",
    );
    assert!(
        message.as_str().unwrap().contains("-3"),
        "the server's message: {message}"
    );
    let input =
        browser.eval("return document.querySelector('input[data-field=\"samples\"]').value");
    assert_eq!(input, json!("-3"), "the field's value beside its error");
    browser.screenshot("submit-error.png", &dirs);
}

/// Every page of `GET /v1/workers` (page_size 100, the dashboard's page): the workers' names,
/// page by page.
fn worker_pages(server: &Server) -> Vec<Vec<String>> {
    let mut pages = Vec::new();
    let mut token: Option<String> = None;
    loop {
        let mut url = format!("{}/v1/workers?page_size=100", server.url);
        if let Some(t) = &token {
            url.push_str(&format!("&page_token={t}"));
        }
        let page = request("GET", &url, None, Some(CLIENT), &[]).json();
        pages.push(
            page["workers"]
                .as_array()
                .unwrap()
                .iter()
                .map(|w| w["worker"].as_str().unwrap().to_string())
                .collect(),
        );
        match page["next_page_token"].as_str() {
            Some(t) => token = Some(t.to_string()),
            None => return pages,
        }
    }
}

/// `vbi_workers_recent` of the server's `/metrics`.
fn workers_recent(server: &Server) -> u64 {
    let text = request(
        "GET",
        &format!("{}/metrics", server.url),
        None,
        Some(CLIENT),
        &[],
    )
    .body;
    text.lines()
        .find_map(|l| l.strip_prefix("vbi_workers_recent "))
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no vbi_workers_recent in /metrics:\n{text}"))
}

#[test]
fn the_dashboard_pages_its_workers_and_offers_each_export_in_chromium() {
    let Some(browser) = Browser::start() else {
        vbi_tests::skip(
            "dashboard workers and export in chromium",
            "chromium or chromedriver is not installed (apt-get install chromium \
             chromium-driver; .ci/test installs them)",
        );
        return;
    };
    let dirs = screenshot_dirs();
    let server = Server::start(&[
        "--local-workers",
        "0",
        "--client-token",
        CLIENT,
        "--worker-token",
        WORKER,
    ]);
    let wait = Duration::from_secs(60);
    // One phase set: the export's size estimate is then exact (docs/service.md §2).
    let reply = server.post(
        "/v1/studies",
        &ishigami("browser export", 256, 1).to_string(),
        Some(CLIENT),
    );
    assert_eq!(reply.status, 201, "{}", reply.body);
    let id = reply.json()["id"].as_str().unwrap().to_string();

    // More workers than one page, recorded cheaply: each name leases a batch and gives it back.
    let fakes = 130;
    for i in 0..fakes {
        let lease = request(
            "POST",
            &format!("{}/v1/leases?wait=0", server.url),
            Some(&json!({ "worker": format!("paged-{i:03}") }).to_string()),
            Some(WORKER),
            &[],
        );
        assert_eq!(lease.status, 200, "{}", lease.body);
        let lease = lease.json();
        let released = request(
            "POST",
            &format!("{}/v1/batches/{}/release", server.url, lease["batch_id"]),
            Some(&json!({ "attempt": lease["attempt"] }).to_string()),
            Some(WORKER),
            &[("Lease-Secret", lease["secret"].as_str().unwrap())],
        );
        assert_eq!(released.status, 204, "{}", released.body);
    }
    let _worker = Worker::start(&server.url, &["--token", WORKER]);
    vbi_tests::wait_until(Duration::from_secs(120), || {
        let url = format!("{}/v1/studies/{id}", server.url);
        request("GET", &url, None, Some(CLIENT), &[]).json()["state"] == "succeeded"
    });
    let pages = worker_pages(&server);
    assert_eq!(pages.len(), 2, "two pages of workers: {pages:?}");
    assert!(pages[1].len() > fakes - 100, "{pages:?}");

    browser.goto(&format!("{}/#/study/{id}", server.url));
    browser.wait_for(
        "the token panel",
        wait,
        "return !document.getElementById('token-panel').hidden",
    );
    browser.type_into("#token-input", CLIENT);
    browser.click("#token-save");

    // The first page only, said so, with the "More workers" control.
    let names =
        "return [...document.querySelectorAll('#workers tbody tr')].map(r => r.dataset.worker)";
    let first = browser.wait_for(
        "the first page of workers",
        wait,
        &format!("const n = (() => {{ {names} }})(); return n.length ? n : null"),
    );
    assert_eq!(first, json!(pages[0]), "the first page, in the API's order");
    let shown = browser.eval(
        "const s = document.getElementById('workers-shown'); \
         return [s.dataset.shown, s.dataset.more, s.textContent, \
                 document.getElementById('workers-more').hidden]",
    );
    assert_eq!(shown[0], json!("100"));
    assert_eq!(shown[1], json!("true"));
    assert!(
        shown[2]
            .as_str()
            .unwrap()
            .starts_with("Showing 100 workers")
            && shown[2].as_str().unwrap().contains("more exist"),
        "{shown}"
    );
    assert_eq!(shown[3], json!(false), "the More control is shown");
    // The count of workers seen in the last minute, as /metrics gives it (read again until the
    // page and the metrics agree: the minute's window moves).
    let mut agreed = None;
    for _ in 0..50 {
        let recent = workers_recent(&server);
        let on_page =
            browser.eval("return document.getElementById('workers-recent').dataset.recent");
        if on_page == json!(recent.to_string()) {
            agreed = Some(recent);
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let recent = agreed.expect("the page's count of recent workers equals /metrics'");
    assert_eq!(
        recent as usize,
        pages.iter().map(Vec::len).sum::<usize>(),
        "every worker was seen in the last minute"
    );

    // "More workers" appends the second page and, the last one, hides itself.
    browser.click("#workers-more");
    let all = browser.wait_for(
        "the second page of workers",
        wait,
        &format!("const n = (() => {{ {names} }})(); return n.length > 100 ? n : null"),
    );
    assert_eq!(all, json!(pages.concat()), "both pages, in the API's order");
    let shown = browser.eval(
        "const s = document.getElementById('workers-shown'); \
         return [s.dataset.shown, s.dataset.more, document.getElementById('workers-more').hidden, \
                 document.getElementById('workers-first').hidden]",
    );
    assert_eq!(
        shown,
        json!([pages.concat().len().to_string(), "false", true, false])
    );
    // Held still over refreshes: still both pages a few refreshes later.
    std::thread::sleep(Duration::from_secs(4));
    assert_eq!(browser.eval(names), json!(pages.concat()));
    browser.eval("document.getElementById('workers-shown').scrollIntoView(); return true");
    browser.screenshot("workers-paged.png", &dirs);
    // "First page only" goes back to the live first page.
    browser.click("#workers-first");
    let again = browser.wait_for(
        "the first page again",
        wait,
        &format!("const n = (() => {{ {names} }})(); return n.length === 100 ? n : null"),
    );
    assert_eq!(again, json!(pages[0]));
    assert_eq!(
        browser.eval("return document.getElementById('workers-more').hidden"),
        json!(false)
    );

    // The export: one link per `inputs` choice and format, each with the size its HEAD gives,
    // which for one phase set is the body's exact length.
    let links = browser.wait_for(
        "the export links",
        wait,
        "const a = [...document.querySelectorAll('#exports a.export')]; \
         return a.length === 6 && a.every(x => x.parentNode.querySelector('.size')) ? \
         a.map(x => [x.dataset.inputs, x.dataset.format, x.getAttribute('href'), \
                     x.parentNode.querySelector('.size').dataset.bytes, \
                     x.parentNode.querySelector('.size').textContent]) : null",
    );
    let links = links.as_array().unwrap();
    let mut seen = Vec::new();
    for link in links {
        let (inputs, format) = (link[0].as_str().unwrap(), link[1].as_str().unwrap());
        seen.push(format!("{inputs}.{format}"));
        let href = link[2].as_str().unwrap();
        assert_eq!(
            href,
            format!("/v1/studies/{id}/export?inputs={inputs}&format={format}")
        );
        let url = format!("{}{href}", server.url);
        let head = ureq::head(&url)
            .set("Authorization", &format!("Bearer {CLIENT}"))
            .call()
            .expect("HEAD of the export");
        let estimate: u64 = head
            .header("Vbi-Export-Size-Estimate")
            .expect("the size estimate")
            .parse()
            .unwrap();
        assert_eq!(link[3], json!(estimate.to_string()), "{link}");
        let body = request("GET", &url, None, Some(CLIENT), &[]);
        assert_eq!(body.status, 200);
        assert_eq!(body.body.len() as u64, estimate, "exact for one phase set");
        // The size in words: three significant digits of SI units.
        let text = link[4].as_str().unwrap().trim_start_matches("≈ ");
        let (value, unit) = text.split_once(' ').unwrap();
        let scale = match unit {
            "B" => 1.0,
            "kB" => 1e3,
            "MB" => 1e6,
            _ => panic!("unit {unit}"),
        };
        let value: f64 = value.parse().unwrap();
        assert!(
            (value * scale / estimate as f64 - 1.0).abs() < 5e-3 && value < 1000.0,
            "{text} for {estimate} bytes"
        );
    }
    assert_eq!(
        seen,
        [
            "all.json",
            "all.csv",
            "groups.json",
            "groups.csv",
            "none.json",
            "none.csv"
        ]
    );
    browser.eval("document.getElementById('exports').scrollIntoView(); return true");
    browser.screenshot("study-export.png", &dirs);
}
