//! The browser dashboard: static files under `server/assets/dashboard/`,
//! embedded in the binary at build time (`build.rs`) and served at `/` and
//! `/dashboard/*`. `pointfoot serve --dashboard-dir DIR` serves them from
//! disk instead, so the page can be edited without a rebuild.

use std::path::{Component, Path, PathBuf};

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/dashboard_assets.rs"));
}

/// Where the dashboard's files come from.
#[derive(Debug, Clone, Default)]
pub enum Assets {
    #[default]
    Embedded,
    Dir(PathBuf),
}

/// The media type of a dashboard file, by its extension.
pub fn content_type(path: &str) -> &'static str {
    match Path::new(path).extension().and_then(|e| e.to_str()) {
        Some("html") => "text/html; charset=utf-8",
        Some("js") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("svg") => "image/svg+xml",
        Some("png") => "image/png",
        Some("json") => "application/json",
        _ => "text/plain; charset=utf-8",
    }
}

/// The embedded file names (paths under `assets/dashboard/`).
pub fn embedded_files() -> impl Iterator<Item = &'static str> {
    embedded::ASSETS.iter().map(|(p, _)| *p)
}

impl Assets {
    /// The file at `path` (relative, `/`-separated), or `None`. Paths that
    /// leave the directory (`..`, absolute) are never served.
    pub fn get(&self, path: &str) -> Option<Vec<u8>> {
        let rel = Path::new(path);
        if !rel.components().all(|c| matches!(c, Component::Normal(_))) {
            return None;
        }
        match self {
            Assets::Embedded => {
                embedded::ASSETS.iter().find(|(p, _)| *p == path).map(|(_, b)| b.to_vec())
            }
            Assets::Dir(dir) => std::fs::read(dir.join(rel)).ok(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_is_embedded_and_paths_stay_inside() {
        let a = Assets::Embedded;
        let page = a.get("index.html").expect("index.html is embedded");
        assert!(String::from_utf8_lossy(&page).contains("<html"));
        for bad in ["../Cargo.toml", "/etc/passwd", "vendor/../../build.rs", ""] {
            assert!(a.get(bad).is_none(), "{bad}");
        }
        let dir =
            Assets::Dir(PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/dashboard")));
        assert_eq!(dir.get("index.html"), Some(page));
        assert!(dir.get("../build.rs").is_none());
        assert_eq!(content_type("app.js"), "text/javascript; charset=utf-8");
    }
}
