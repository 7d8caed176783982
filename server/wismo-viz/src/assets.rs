//! The prebuilt Rerun web viewer (same version as the SDK), as files to serve over HTTP.

use std::sync::OnceLock;

use re_web_viewer_server::WebViewerData;

use crate::VizError;

/// The web viewer files shipped inside `re_web_viewer_server` (index page, JS glue, Wasm).
///
/// The files are embedded in the binary at compile time, so they live for the whole process:
/// handing out `&'static [u8]` lets the HTTP server send the 40 MB Wasm without copying it.
#[derive(Clone, Copy)]
pub struct ViewerAssets {
    data: &'static WebViewerData,
}

/// One file of the web viewer: its MIME type and contents.
#[derive(Clone, Copy, Debug)]
pub struct ViewerAsset {
    /// The `Content-Type` to serve it with (`application/wasm` for the Wasm module).
    pub mime: &'static str,
    /// The file contents.
    pub bytes: &'static [u8],
}

impl std::fmt::Debug for ViewerAssets {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.data.fmt(f)
    }
}

static DATA: OnceLock<Result<WebViewerData, String>> = OnceLock::new();

impl ViewerAssets {
    /// Loads the embedded viewer files (once per process; later calls are free).
    pub fn load() -> Result<ViewerAssets, VizError> {
        let loaded = DATA.get_or_init(|| WebViewerData::load(None).map_err(|e| e.to_string()));
        match loaded {
            Ok(data) => Ok(ViewerAssets { data }),
            Err(reason) => Err(VizError::ViewerAssets(reason.clone())),
        }
    }

    /// The file at `path` (relative to the viewer's root, e.g. `index.html`, `re_viewer_bg.wasm`),
    /// or `None` if the viewer has no such file.
    pub fn get(&self, path: &str) -> Option<ViewerAsset> {
        let data = self.data;
        let (mime, bytes): (&'static str, &'static [u8]) = match path {
            "" | "index.html" => ("text/html; charset=utf-8", data.index_html()),
            "favicon.ico" => ("image/x-icon", data.favicon()),
            "apple-touch-icon.png" => ("image/png", data.apple_touch_icon()),
            "sw.js" => ("text/javascript", data.sw_js()),
            "re_viewer.js" => ("text/javascript", data.viewer_js()),
            "re_viewer_bg.wasm" => ("application/wasm", data.viewer_wasm()),
            "signed-in" => ("text/html; charset=utf-8", data.signed_in_html()),
            "signed-out" => ("text/html; charset=utf-8", data.signed_out_html()),
            _ => return None,
        };
        Some(ViewerAsset { mime, bytes })
    }

    /// The viewer page's URL (below the mount point) that shows the live stream of a gRPC server
    /// at `grpc_url` (`rerun+http://127.0.0.1:PORT/proxy`).
    pub fn index_url_for(grpc_url: &str) -> String {
        format!("index.html?url={}", percent_encode(grpc_url))
    }

    /// The viewer page's URL that opens several sources at once, e.g. a recording and a
    /// blueprint file (`.rbl`) for it: the 0.36 viewer page reads every `url` parameter
    /// (`URLSearchParams.getAll("url")`).
    pub fn index_url_for_sources(urls: &[&str]) -> String {
        let query: Vec<String> = urls
            .iter()
            .map(|u| format!("url={}", percent_encode(u)))
            .collect();
        format!("index.html?{}", query.join("&"))
    }
}

/// Percent-encodes everything but RFC 3986 unreserved characters.
fn percent_encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len() * 3);
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'.' | b'_' | b'~') {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serves_wasm_as_application_wasm() {
        let assets = ViewerAssets::load().unwrap();
        let wasm = assets.get("re_viewer_bg.wasm").unwrap();
        assert_eq!(wasm.mime, "application/wasm");
        // A Wasm module starts with the magic bytes `\0asm`.
        assert_eq!(&wasm.bytes[..4], b"\0asm");
        let index = std::str::from_utf8(assets.get("index.html").unwrap().bytes).unwrap();
        assert!(index.contains("re_viewer.js"));
        assert!(assets.get("../Cargo.toml").is_none());
    }

    #[test]
    fn the_viewer_page_reads_every_url_parameter() {
        let assets = ViewerAssets::load().unwrap();
        let index = std::str::from_utf8(assets.get("index.html").unwrap().bytes).unwrap();
        // What `index_url_for_sources` relies on.
        assert!(index.contains("query.getAll(\"url\")"));
        assert_eq!(
            ViewerAssets::index_url_for_sources(&["/r/s-1.rrd", "/r/review.rbl"]),
            "index.html?url=%2Fr%2Fs-1.rrd&url=%2Fr%2Freview.rbl"
        );
    }

    #[test]
    fn viewer_url_encodes_the_grpc_url() {
        assert_eq!(
            ViewerAssets::index_url_for("rerun+http://127.0.0.1:9876/proxy"),
            "index.html?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy"
        );
    }
}
