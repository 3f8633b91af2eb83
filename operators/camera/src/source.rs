//! Where frames come from, as the `source` param names it.

use std::path::{Path, PathBuf};

/// A parsed `source`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// `v4l2:/dev/videoN`: a local camera through Video4Linux2.
    Device(PathBuf),
    /// `rtsp://…` (`rtsps://` too): a network stream through FFmpeg, retried while it is away.
    Rtsp(String),
    /// `file:PATH`: a video file, read once (or looped), paced by its own timestamps.
    File(PathBuf),
    /// `dir:PATH`: the images in a directory, in name order.
    Dir(PathBuf),
}

impl Source {
    /// Parses `text`; relative file and directory paths resolve against `base`.
    pub fn parse(text: &str, base: &Path) -> Result<Source, String> {
        let text = text.trim();
        if let Some(device) = text.strip_prefix("v4l2:") {
            if device.is_empty() {
                return Err("v4l2: needs a device, e.g. v4l2:/dev/video0".into());
            }
            return Ok(Source::Device(PathBuf::from(device)));
        }
        if text.starts_with("rtsp://") || text.starts_with("rtsps://") {
            if text
                .split_once("://")
                .is_some_and(|(_, rest)| rest.is_empty())
            {
                return Err("an RTSP URL needs a host, e.g. rtsp://192.168.42.1/live".into());
            }
            return Ok(Source::Rtsp(text.to_owned()));
        }
        if let Some(path) = text.strip_prefix("file:") {
            return non_empty(path, "file:").map(|p| Source::File(base.join(p)));
        }
        if let Some(path) = text.strip_prefix("dir:") {
            return non_empty(path, "dir:").map(|p| Source::Dir(base.join(p)));
        }
        Err(format!(
            "'{text}' is no camera source: use v4l2:/dev/video0, rtsp://HOST/PATH, \
             file:VIDEO or dir:IMAGES"
        ))
    }

    /// Local sources end in an exit when they fail; a network source is retried.
    pub fn is_network(&self) -> bool {
        matches!(self, Source::Rtsp(_))
    }

    /// Finite sources end (or loop); a device or stream runs until stopped.
    pub fn is_finite(&self) -> bool {
        matches!(self, Source::File(_) | Source::Dir(_))
    }
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Device(path) => write!(f, "v4l2:{}", path.display()),
            Source::Rtsp(url) => f.write_str(&redacted(url)),
            Source::File(path) => write!(f, "file:{}", path.display()),
            Source::Dir(path) => write!(f, "dir:{}", path.display()),
        }
    }
}

/// An RTSP URL without its password, for log lines: the one in `user:password@` and any
/// query value whose name says it is one (`?user=admin&password=…`, as cheap IP cameras take it).
fn redacted(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_owned();
    };
    let host_end = rest.find('/').unwrap_or(rest.len());
    let (authority, path) = rest.split_at(host_end);
    let authority = match authority.rsplit_once('@') {
        Some((user, host)) => {
            let user = user.split(':').next().unwrap_or_default();
            format!("{user}:***@{host}")
        }
        None => authority.to_owned(),
    };
    let path = match path.split_once('?') {
        Some((path, query)) => {
            let query: Vec<String> = query
                .split('&')
                .map(|pair| match pair.split_once('=') {
                    Some((name, _)) if is_secret(name) => format!("{name}=***"),
                    _ => pair.to_owned(),
                })
                .collect();
            format!("{path}?{}", query.join("&"))
        }
        None => path.to_owned(),
    };
    format!("{scheme}://{authority}{path}")
}

fn is_secret(name: &str) -> bool {
    let name = name.to_ascii_lowercase();
    ["pass", "pwd", "secret", "token", "key"]
        .iter()
        .any(|word| name.contains(word))
}

fn non_empty<'a>(path: &'a str, prefix: &str) -> Result<&'a str, String> {
    if path.is_empty() {
        Err(format!("{prefix} needs a path"))
    } else {
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_form_parses_and_relative_paths_resolve_at_the_flow() {
        let base = Path::new("/flows");
        assert_eq!(
            Source::parse("v4l2:/dev/video2", base),
            Ok(Source::Device("/dev/video2".into()))
        );
        assert_eq!(
            Source::parse("rtsp://192.168.42.1/live", base),
            Ok(Source::Rtsp("rtsp://192.168.42.1/live".into()))
        );
        assert_eq!(
            Source::parse("file:clips/a.avi", base),
            Ok(Source::File("/flows/clips/a.avi".into()))
        );
        assert_eq!(
            Source::parse("dir:/data/frames", base),
            Ok(Source::Dir("/data/frames".into()))
        );
        for bad in [
            "",
            "/dev/video0",
            "http://x",
            "v4l2:",
            "file:",
            "dir:",
            "rtsp://",
        ] {
            assert!(Source::parse(bad, base).is_err(), "{bad}");
        }
    }

    #[test]
    fn logs_never_show_a_password() {
        let source = Source::Rtsp("rtsp://admin:hunter2@10.0.0.5:554/stream".into());
        assert_eq!(source.to_string(), "rtsp://admin:***@10.0.0.5:554/stream");
        let query = Source::Rtsp("rtsp://10.0.0.5/cam?user=admin&password=hunter2&ch=1".into());
        assert_eq!(
            query.to_string(),
            "rtsp://10.0.0.5/cam?user=admin&password=***&ch=1"
        );
        let plain = Source::Rtsp("rtsp://10.0.0.5/live".into());
        assert_eq!(plain.to_string(), "rtsp://10.0.0.5/live");
    }
}
