// The embedded Rerun viewer (served at /viewer/) seen from the page that embeds it: its
// `WebHandle`, through which the recordings page moves the time cursor and the cell editor
// shows the recording of the world it edits.

/** The `WebHandle` of the viewer in `frame` (same origin), once it has one. The 0.36.3
 * index.html means to keep it as `window._handle`, but sets that from the value `start()`
 * resolves to, which is `undefined`; the handle itself lives in a local variable. Its one
 * repeated call is `has_panicked()`, once a second from the page's panic check: wrapping that
 * method on the class (the `wasm_bindgen` global of re_viewer.js) hands over the handle. */
export function viewerHandle(frame) {
  const win = frame.contentWindow;
  if (!win) return undefined;
  try {
    if (win._handle) return win._handle;
    if (win.wismoHandle) return win.wismoHandle;
  } catch {
    return undefined; // another origin's document (the browser's error page): no viewer here
  }
  let WebHandle;
  try {
    // A top-level `let` of a classic script: a global binding, but no property of `window`.
    WebHandle = win.eval('typeof wasm_bindgen === "undefined" ? undefined : wasm_bindgen.WebHandle');
  } catch {
    return undefined; // not (yet) the viewer's document
  }
  const proto = WebHandle?.prototype;
  if (proto && typeof proto.has_panicked === 'function' && !proto.has_panicked.wismo) {
    const original = proto.has_panicked;
    const wrapped = function hasPanicked(...args) {
      win.wismoHandle = this;
      return original.apply(this, args);
    };
    wrapped.wismo = true;
    proto.has_panicked = wrapped;
  }
  return undefined;
}

/** Makes recording `id` the one the viewer in `frame` shows, once its data have arrived (the
 * live stream carries every recording of the server: its world's, each session's, each editing
 * cell's). Sets `frame.dataset.recording` to `id` when it holds, `failed` after `timeoutMs`. */
export async function showRecording(frame, id, timeoutMs = 60_000) {
  const deadline = Date.now() + timeoutMs;
  frame.dataset.wanted = id;
  while (Date.now() < deadline && frame.isConnected && frame.dataset.wanted === id) {
    const handle = viewerHandle(frame);
    if (handle) {
      if (handle.get_active_recording_id() === id) {
        frame.dataset.recording = id;
        return true;
      }
      handle.set_active_recording_id(id);
    }
    await new Promise((done) => setTimeout(done, 250));
  }
  if (frame.dataset.wanted === id) frame.dataset.recording = 'failed';
  return false;
}

/** The embedded viewer's address for the live stream, read through the workbench itself
 * (`/rerun.sdk_comms.v1alpha1.MessageProxyService/…` on this origin): nothing the viewer asks
 * for leaves the page's origin, and the gRPC server's own port need not be reachable. */
export function liveViewerSrc() {
  const scheme = location.protocol === 'https:' ? 'rerun+https' : 'rerun+http';
  return `/viewer/index.html?url=${encodeURIComponent(`${scheme}://${location.host}/proxy`)}`;
}
