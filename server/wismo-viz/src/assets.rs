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

/// The viewer's page as the workbench serves it ([`offline_index`]), made once.
static OFFLINE_INDEX: OnceLock<Result<String, String>> = OnceLock::new();

/// The stylesheet and connection hints the shipped page loads from Google Fonts. The viewer
/// draws with the fonts built into its Wasm; the page's own few lines of text fall back to the
/// browser's sans-serif.
const FONT_LINKS: &str = r#"    <link rel="preconnect" href="https://fonts.googleapis.com" />
    <link rel="preconnect" href="https://fonts.gstatic.com" crossorigin />
    <link
      href="https://fonts.googleapis.com/css2?family=Inter:wght@100;500&display=swap"
      rel="stylesheet"
    />
"#;

/// The shipped page's manifest option (empty unless `?manifest_url=`: the viewer then fetches
/// the examples manifest from app.rerun.io).
const MANIFEST_OPTION: &str = r#"manifest_url: query.get("manifest_url"),"#;

/// The workbench's examples manifest: none (the welcome screen lists no examples).
const EXAMPLES_MANIFEST: &[u8] = b"[]";

/// Runs before anything else on the viewer's page. The 0.36 web viewer sends usage analytics
/// to tel.rerun.io with no option to turn them off (only its notebook mode skips them), and
/// logs every debug line of its Wasm to the console (its web log filter is fixed at `debug`).
/// So on this page no request leaves the page's origin — fetch, XMLHttpRequest, sendBeacon and
/// WebSocket refuse other origins before anything is sent, saying so once per origin as a
/// warning — and the console gets warnings and errors only.
const OFFLINE_GUARD: &str = r#"    <script>
      // Served by the workbench: nothing leaves this origin, and the console gets warnings
      // and errors only (see wismo-viz/src/assets.rs).
      (() => {
        const here = location.origin;
        const told = new Set();
        const outside = (u) => {
          try {
            const url = new URL(String(u).replace(/^ws(s?):/, "http$1:"), location.href);
            return url.protocol !== "data:" && url.protocol !== "blob:" && url.origin !== here;
          } catch {
            return false;
          }
        };
        const refuse = (u) => {
          const origin = (() => { try { return new URL(String(u)).origin; } catch { return String(u); } })();
          if (!told.has(origin)) {
            told.add(origin);
            console.warn(`workbench: the viewer's request to ${origin} was not sent (the workbench works offline)`);
          }
          return new TypeError(`not sent: ${origin} is outside the workbench`);
        };
        const fetchHere = window.fetch.bind(window);
        window.fetch = (input, init) => {
          const u = input instanceof Request ? input.url : input;
          return outside(u) ? Promise.reject(refuse(u)) : fetchHere(input, init);
        };
        const open = XMLHttpRequest.prototype.open;
        XMLHttpRequest.prototype.open = function openHere(method, u, ...rest) {
          if (outside(u)) throw refuse(u);
          return open.call(this, method, u, ...rest);
        };
        if (navigator.sendBeacon) {
          const beacon = navigator.sendBeacon.bind(navigator);
          navigator.sendBeacon = (u, data) => (outside(u) ? (refuse(u), false) : beacon(u, data));
        }
        const Socket = window.WebSocket;
        window.WebSocket = function WebSocketHere(u, protocols) {
          if (outside(u)) throw refuse(u);
          return new Socket(u, protocols);
        };
        window.WebSocket.prototype = Socket.prototype;
        for (const level of ["debug", "log", "info", "trace"]) console[level] = () => {};
      })();
    </script>
"#;

/// The shipped page made to work offline: no Google Fonts, the examples manifest ours (empty),
/// [`OFFLINE_GUARD`] first in the head. Fails, naming what is missing, when a new viewer
/// version's page no longer has what this changes (so an upgrade cannot silently go online).
fn offline_index(shipped: &str) -> Result<String, String> {
    for (what, text) in [
        ("the Google Fonts links", FONT_LINKS),
        ("the manifest_url option", MANIFEST_OPTION),
        ("<head>", "<head>\n"),
    ] {
        if !shipped.contains(text) {
            return Err(format!(
                "the viewer's index.html has changed: {what} not found, so it cannot be served offline"
            ));
        }
    }
    Ok(shipped
        .replacen(FONT_LINKS, "", 1)
        .replacen(
            MANIFEST_OPTION,
            r#"manifest_url: query.get("manifest_url") ?? new URL("examples_manifest.json", location.href).href,"#,
            1,
        )
        .replacen("<head>\n", &format!("<head>\n{OFFLINE_GUARD}"), 1))
}

impl ViewerAssets {
    /// Loads the embedded viewer files (once per process; later calls are free).
    pub fn load() -> Result<ViewerAssets, VizError> {
        let loaded = DATA.get_or_init(|| WebViewerData::load(None).map_err(|e| e.to_string()));
        let data = loaded
            .as_ref()
            .map_err(|reason| VizError::ViewerAssets(reason.clone()))?;
        OFFLINE_INDEX
            .get_or_init(|| {
                let shipped = std::str::from_utf8(data.index_html()).map_err(|e| e.to_string())?;
                offline_index(shipped)
            })
            .as_ref()
            .map_err(|reason| VizError::ViewerAssets(reason.clone()))?;
        Ok(ViewerAssets { data })
    }

    /// The file at `path` (relative to the viewer's root, e.g. `index.html`, `re_viewer_bg.wasm`),
    /// or `None` if the viewer has no such file.
    pub fn get(&self, path: &str) -> Option<ViewerAsset> {
        let data = self.data;
        let (mime, bytes): (&'static str, &'static [u8]) = match path {
            "" | "index.html" => match OFFLINE_INDEX.get() {
                Some(Ok(page)) => ("text/html; charset=utf-8", page.as_bytes()),
                _ => return None,
            },
            "examples_manifest.json" => ("application/json", EXAMPLES_MANIFEST),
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
    fn the_viewer_page_asks_nothing_from_outside() {
        let assets = ViewerAssets::load().unwrap();
        let index = std::str::from_utf8(assets.get("index.html").unwrap().bytes).unwrap();
        assert!(!index.contains("fonts.googleapis.com"), "no Google Fonts");
        assert!(!index.contains("fonts.gstatic.com"), "no Google Fonts");
        assert!(index.contains(r#"new URL("examples_manifest.json", location.href)"#));
        // The guard runs before the viewer's own scripts.
        let guard = index.find("window.fetch = ").unwrap();
        assert!(guard < index.find("re_viewer.js").unwrap());
        let manifest = assets.get("examples_manifest.json").unwrap();
        assert_eq!(manifest.mime, "application/json");
        assert_eq!(manifest.bytes, b"[]");
        // A page without what the change needs is refused, not served as it is.
        assert!(offline_index("<html><head>\n</head></html>").is_err());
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
