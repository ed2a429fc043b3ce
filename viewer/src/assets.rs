//! The page and its scripts, built into the binary: the viewer needs no files beside it and no
//! network. three.js is the npm package `three`, pinned in `viewer/web/package.json` and copied
//! into `viewer/web/vendor/` by `scripts/vendor-web.sh`, with its licence.

/// Path, content type, body.
const ASSETS: &[(&str, &str, &[u8])] = &[
    ("/", "text/html; charset=utf-8", include_bytes!("../web/index.html")),
    ("/index.html", "text/html; charset=utf-8", include_bytes!("../web/index.html")),
    ("/viewer.js", "text/javascript; charset=utf-8", include_bytes!("../web/viewer.js")),
    ("/viewer.css", "text/css; charset=utf-8", include_bytes!("../web/viewer.css")),
    (
        "/vendor/three/three.module.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../web/vendor/three/three.module.js"),
    ),
    (
        "/vendor/three/three.core.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../web/vendor/three/three.core.js"),
    ),
    (
        "/vendor/three/OrbitControls.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../web/vendor/three/OrbitControls.js"),
    ),
    (
        "/vendor/three/LICENSE",
        "text/plain; charset=utf-8",
        include_bytes!("../web/vendor/three/LICENSE"),
    ),
];

/// The file served at exactly `path` (undecoded, so `%2e%2e` never names a parent), if any.
pub fn find(path: &str) -> Option<(&'static str, &'static [u8])> {
    ASSETS.iter().find(|(p, _, _)| *p == path).map(|(_, mime, body)| (*mime, *body))
}

#[cfg(test)]
mod tests {
    #[test]
    fn only_listed_paths_are_found() {
        assert!(super::find("/viewer.js").is_some());
        for p in [
            "/../Cargo.toml",
            "/vendor/../viewer.js",
            "/%2e%2e/Cargo.toml",
            "/viewer.js/",
            "viewer.js",
        ] {
            assert!(super::find(p).is_none(), "{p}");
        }
    }
}
