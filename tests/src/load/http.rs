//! A small HTTP/1.1 client over a bounded pool of keep-alive connections, enough for the load
//! generator to speak the service's protocol from thousands of tasks without a socket each
//! (the server answers with `Content-Length`, or chunks for a streamed document).

use std::io;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use tokio::net::TcpStream;
use tokio::sync::Semaphore;

/// One answer: its status and its body.
#[derive(Debug, Clone)]
pub struct Answer {
    /// The HTTP status.
    pub status: u16,
    /// The body, de-chunked.
    pub body: Vec<u8>,
}

/// A connection and the bytes read from it but not yet consumed (the workspace's tokio has no
/// `io-util`: reads and writes go through `try_read` and `try_write`).
struct Connection {
    tcp: TcpStream,
    buffer: Vec<u8>,
}

impl Connection {
    async fn write_all(&mut self, mut bytes: &[u8]) -> io::Result<()> {
        while !bytes.is_empty() {
            self.tcp.writable().await?;
            match self.tcp.try_write(bytes) {
                Ok(n) => bytes = &bytes[n..],
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// Reads more bytes into the buffer; `false` at the end of the stream.
    async fn fill(&mut self) -> io::Result<bool> {
        let mut chunk = [0u8; 16 << 10];
        loop {
            self.tcp.readable().await?;
            match self.tcp.try_read(&mut chunk) {
                Ok(0) => return Ok(false),
                Ok(n) => {
                    self.buffer.extend_from_slice(&chunk[..n]);
                    return Ok(true);
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// The next line, without its end; `None` at the end of the stream before any byte.
    async fn line(&mut self) -> io::Result<Option<String>> {
        loop {
            if let Some(at) = self.buffer.iter().position(|&b| b == b'\n') {
                let line: Vec<u8> = self.buffer.drain(..=at).collect();
                let text = String::from_utf8_lossy(&line);
                return Ok(Some(text.trim_end_matches(['\r', '\n']).to_string()));
            }
            if !self.fill().await? {
                return if self.buffer.is_empty() {
                    Ok(None)
                } else {
                    Err(io::ErrorKind::UnexpectedEof.into())
                };
            }
        }
    }

    /// The next `n` bytes.
    async fn exact(&mut self, n: usize) -> io::Result<Vec<u8>> {
        while self.buffer.len() < n {
            if !self.fill().await? {
                return Err(io::ErrorKind::UnexpectedEof.into());
            }
        }
        Ok(self.buffer.drain(..n).collect())
    }
}

/// A pool of at most `connections` connections to one server, shared by tasks.
#[derive(Clone)]
pub struct Pool {
    address: SocketAddr,
    idle: Arc<Mutex<Vec<Connection>>>,
    slots: Arc<Semaphore>,
}

impl Pool {
    /// A pool to `address` of at most `connections` open at once.
    pub fn new(address: SocketAddr, connections: usize) -> Pool {
        Pool {
            address,
            idle: Arc::new(Mutex::new(Vec::new())),
            slots: Arc::new(Semaphore::new(connections.max(1))),
        }
    }

    /// Sends `method path` with `headers` and `body` (JSON when not empty) and reads the
    /// answer. A kept-alive connection the server had closed is replaced once, before any of
    /// the answer was read.
    pub async fn send(
        &self,
        method: &str,
        path: &str,
        headers: &[(&str, &str)],
        body: &[u8],
    ) -> io::Result<Answer> {
        let _slot = self.slots.acquire().await.map_err(io::Error::other)?;
        let mut request = format!("{method} {path} HTTP/1.1\r\nHost: {}\r\n", self.address);
        for (name, value) in headers {
            request.push_str(&format!("{name}: {value}\r\n"));
        }
        if !body.is_empty() {
            request.push_str("Content-Type: application/json\r\n");
        }
        request.push_str(&format!("Content-Length: {}\r\n\r\n", body.len()));
        let mut bytes = request.into_bytes();
        bytes.extend_from_slice(body);
        let reused = self.idle.lock().map(|mut i| i.pop()).unwrap_or(None);
        if let Some(mut conn) = reused {
            match exchange(&mut conn, &bytes).await {
                Ok((answer, keep)) => {
                    self.put_back(conn, keep);
                    return Ok(answer);
                }
                Err(Exchange::Unanswered(_)) => {}
                Err(Exchange::Broken(e)) => return Err(e),
            }
        }
        let tcp = TcpStream::connect(self.address).await?;
        tcp.set_nodelay(true)?;
        let mut conn = Connection {
            tcp,
            buffer: Vec::new(),
        };
        match exchange(&mut conn, &bytes).await {
            Ok((answer, keep)) => {
                self.put_back(conn, keep);
                Ok(answer)
            }
            Err(Exchange::Unanswered(e) | Exchange::Broken(e)) => Err(e),
        }
    }

    fn put_back(&self, conn: Connection, keep: bool) {
        if keep {
            if let Ok(mut idle) = self.idle.lock() {
                idle.push(conn);
            }
        }
    }
}

/// Why an exchange failed: before any byte of the answer (the request may be sent again on a
/// fresh connection), or after.
enum Exchange {
    Unanswered(io::Error),
    Broken(io::Error),
}

/// Writes the request and reads the answer; also says whether the connection may be kept.
async fn exchange(conn: &mut Connection, request: &[u8]) -> Result<(Answer, bool), Exchange> {
    conn.write_all(request)
        .await
        .map_err(Exchange::Unanswered)?;
    let line = match conn.line().await {
        Ok(Some(line)) => line,
        Ok(None) => return Err(Exchange::Unanswered(io::ErrorKind::UnexpectedEof.into())),
        Err(e) => return Err(Exchange::Unanswered(e)),
    };
    read_rest(conn, &line).await.map_err(Exchange::Broken)
}

async fn read_rest(conn: &mut Connection, status_line: &str) -> io::Result<(Answer, bool)> {
    let bad = |what: &str| io::Error::new(io::ErrorKind::InvalidData, what.to_string());
    let eof = || io::Error::from(io::ErrorKind::UnexpectedEof);
    let status: u16 = status_line
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| bad("status line"))?;
    let (mut length, mut chunked, mut keep) = (None, false, true);
    loop {
        let line = conn.line().await?.ok_or_else(eof)?;
        if line.is_empty() {
            break;
        }
        let Some((name, value)) = line.split_once(':') else {
            continue;
        };
        let (name, value) = (name.to_ascii_lowercase(), value.trim());
        match name.as_str() {
            "content-length" => length = Some(value.parse().map_err(|_| bad("length"))?),
            "transfer-encoding" => chunked = value.eq_ignore_ascii_case("chunked"),
            "connection" => keep = !value.eq_ignore_ascii_case("close"),
            _ => {}
        }
    }
    let mut body = Vec::new();
    if chunked {
        loop {
            let size = conn.line().await?.ok_or_else(eof)?;
            let size = usize::from_str_radix(size.trim().split(';').next().unwrap_or(""), 16)
                .map_err(|_| bad("chunk size"))?;
            body.extend(conn.exact(size).await?);
            conn.exact(2).await?;
            if size == 0 {
                break;
            }
        }
    } else if let Some(length) = length {
        body = conn.exact(length).await?;
    }
    Ok((Answer { status, body }, keep))
}
