// The access token for this tab: taken from the `#token=` fragment of the URL the server printed
// at start (browsers never send a fragment to a server), kept in sessionStorage for the tab and
// removed from the address bar. Every same-origin fetch then carries
// `Authorization: Bearer <token>`; without a token the pages can still watch (reads are open on
// loopback) but writes answer 401. Loaded as a classic script before the page's modules.
(() => {
  const KEY = 'wismo-token';
  const match = /(?:^#|&)token=([^&]+)/.exec(location.hash);
  if (match) {
    sessionStorage.setItem(KEY, decodeURIComponent(match[1]));
    const rest = location.hash.replace(/(?:^#|&)token=[^&]+/, '').replace(/^&/, '');
    history.replaceState(null, '', location.pathname + location.search + (rest ? `#${rest}` : ''));
  }
  const token = sessionStorage.getItem(KEY);
  if (!token) return;
  const original = window.fetch.bind(window);
  window.fetch = (input, init = {}) => {
    const target = new URL(input instanceof Request ? input.url : String(input), location.href);
    if (target.origin !== location.origin) return original(input, init);
    const headers = new Headers(init.headers ?? (input instanceof Request ? input.headers : undefined));
    if (!headers.has('Authorization')) headers.set('Authorization', `Bearer ${token}`);
    return original(input, { ...init, headers });
  };
})();
