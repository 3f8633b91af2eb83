//! Facts about the machine this process runs on.

/// This machine's name as other machines are told it (owner tokens, an agent's `info`), made
/// safe for a key chunk.
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|name| name.trim().replace(['/', '*', '$', '?', '#', '@'], "_"))
        .filter(|name| !name.is_empty())
        .unwrap_or_else(|| "localhost".to_owned())
}

/// Whether `127.0.0.1:port` is free for a router or an agent: TCP for plain flows, UDP for
/// secured ones (QUIC), so a secured and a plain one never both think they host it.
pub fn port_is_free(port: u16) -> bool {
    std::net::TcpListener::bind(("127.0.0.1", port)).is_ok()
        && std::net::UdpSocket::bind(("127.0.0.1", port)).is_ok()
}
