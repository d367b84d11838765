//! Lease secrets: drawn at each claim, known only to the claiming worker, and compared in
//! constant time on every fenced request (docs/service.md §3.3).

use super::error::QueueError;
use vbi_shared::api::LeaseSecret;

/// A fresh lease secret: 128 random bits from the thread's cryptographic generator (seeded by
/// the operating system), as 32 lowercase hex digits.
pub fn new_secret() -> LeaseSecret {
    const HEX: &[u8; 16] = b"0123456789abcdef";
    let bytes: [u8; 16] = rand::random();
    let text: String = bytes
        .iter()
        .flat_map(|b| [HEX[usize::from(b >> 4)], HEX[usize::from(b & 15)]])
        .map(char::from)
        .collect();
    LeaseSecret::new(text)
}

/// Checks that `secret` is the secret of the batch's last lease, in constant time.
pub(super) fn check_secret(
    stored: Option<&str>,
    batch_id: i64,
    secret: &str,
) -> Result<(), QueueError> {
    if stored.is_some_and(|s| LeaseSecret::new(s).matches(secret)) {
        Ok(())
    } else {
        Err(QueueError::NotHolder(batch_id))
    }
}
