//! The `url` param: which transport reaches the autopilot, parsed once (in `check`) into the
//! address string the `mavlink` crate connects to.

use std::{fmt, path::PathBuf};

/// Where the autopilot is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Url {
    /// Listen for UDP on `HOST:PORT`; replies go to whoever sent last (`udpin:0.0.0.0:14550`).
    UdpIn(String),
    /// Connect over TCP to `HOST:PORT` (`tcpout:127.0.0.1:5760`).
    TcpOut(String),
    /// A serial device at a baud rate (`serial:/dev/ttyACM0:57600`).
    Serial { device: PathBuf, baud: u32 },
    /// A telemetry log, read once (`file:flight.tlog`).
    File(PathBuf),
}

impl Url {
    /// Parses `url`; the error says what form was expected.
    pub fn parse(url: &str) -> Result<Url, String> {
        let Some((scheme, rest)) = url.split_once(':') else {
            return Err(format!(
                "{url:?} has no scheme: use udpin:HOST:PORT, tcpout:HOST:PORT, \
                 serial:DEVICE:BAUD or file:PATH"
            ));
        };
        match scheme {
            "udpin" => host_port(scheme, rest).map(Url::UdpIn),
            "tcpout" => host_port(scheme, rest).map(Url::TcpOut),
            "serial" => {
                let Some((device, baud)) = rest.rsplit_once(':') else {
                    return Err(format!("{url:?}: use serial:DEVICE:BAUD"));
                };
                let baud =
                    baud.parse::<u32>().ok().filter(|b| *b > 0).ok_or_else(|| {
                        format!("{url:?}: baud {baud:?} is not a positive number")
                    })?;
                if device.is_empty() {
                    return Err(format!("{url:?}: no device (serial:/dev/ttyACM0:57600)"));
                }
                Ok(Url::Serial {
                    device: device.into(),
                    baud,
                })
            }
            "file" if !rest.is_empty() => Ok(Url::File(rest.into())),
            "file" => Err(format!("{url:?}: no path (file:PATH)")),
            _ => Err(format!(
                "unknown scheme {scheme:?}: use udpin:, tcpout:, serial: or file:"
            )),
        }
    }

    /// The address the `mavlink` crate connects to.
    pub fn address(&self) -> String {
        match self {
            Url::UdpIn(a) => format!("udpin:{a}"),
            Url::TcpOut(a) => format!("tcpout:{a}"),
            Url::Serial { device, baud } => format!("serial:{}:{baud}", device.display()),
            Url::File(path) => format!("file:{}", path.display()),
        }
    }

    /// A network link: not answering is retried (until the connect timeout), not fatal.
    pub fn is_network(&self) -> bool {
        matches!(self, Url::UdpIn(_) | Url::TcpOut(_))
    }
}

impl fmt::Display for Url {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.address())
    }
}

fn host_port(scheme: &str, rest: &str) -> Result<String, String> {
    let port = rest
        .rsplit_once(':')
        .and_then(|(host, port)| (!host.is_empty()).then_some(port))
        .and_then(|port| port.parse::<u16>().ok())
        .filter(|port| *port > 0);
    match port {
        Some(_) => Ok(rest.to_owned()),
        None => Err(format!(
            "{scheme}:{rest}: use {scheme}:HOST:PORT (a port in 1..=65535)"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_scheme_parses_and_prints_back() {
        for url in [
            "udpin:0.0.0.0:14550",
            "tcpout:127.0.0.1:5760",
            "serial:/dev/ttyACM0:57600",
            "file:flight.tlog",
        ] {
            assert_eq!(Url::parse(url).unwrap().address(), url);
        }
    }

    #[test]
    fn bad_urls_say_what_was_expected() {
        for bad in [
            "14550",
            "udp:1.2.3.4:5",
            "udpin:0.0.0.0",
            "udpin::14550",
            "tcpout:host:0",
            "tcpout:host:99999",
            "serial:/dev/ttyACM0",
            "serial:/dev/ttyACM0:0",
            "serial::57600",
            "file:",
        ] {
            assert!(Url::parse(bad).is_err(), "{bad}");
        }
    }
}
