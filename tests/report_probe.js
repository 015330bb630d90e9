// Appended to a page by tests/browser_check.py: after the load event, writes what the browser
// laid out into a pre element (id __bcfrepl_check__) as JSON, read back through --dump-dom.
window.addEventListener('load', () => {
  const W = window.innerWidth;
  const clipped = el => { for (let p = el.parentElement; p; p = p.parentElement) {
      const s = getComputedStyle(p); if (s.overflowX === 'auto' || s.overflowX === 'scroll' || s.overflowX === 'hidden') return p; }
    return null; };
  const over = [], innerScroll = [];
  for (const el of document.body.querySelectorAll('*')) {
    if (el.id === '__bcfrepl_check__') continue;
    const r = el.getBoundingClientRect();
    if (r.right > W + 0.5 && !clipped(el)) over.push({tag: el.tagName, id: el.id, cls: el.className, right: r.right});
  }
  for (const el of document.querySelectorAll('.scroll')) {
    if (el.scrollWidth > el.clientWidth + 1) innerScroll.push({tag: el.tagName, first: (el.textContent || '').slice(0, 60),
                                                               scrollWidth: el.scrollWidth, clientWidth: el.clientWidth});
  }
  const top = el => el ? el.getBoundingClientRect().top + window.scrollY : null;
  const out = {
    innerWidth: W, scrollWidth: document.documentElement.scrollWidth, bodyScrollWidth: document.body.scrollWidth,
    scrollHeight: document.documentElement.scrollHeight, overflowing: over.slice(0, 20), n_overflowing: over.length,
    inner_scroll: innerScroll,
    images: [...document.images].map(i => ({alt: i.alt, complete: i.complete, naturalWidth: i.naturalWidth,
                                             width: i.getBoundingClientRect().width})),
    sections: [...document.querySelectorAll('section')].map(s => ({id: s.id, cls: s.className, height: s.offsetHeight,
                top: top(s), title: (s.querySelector('h2') || {}).textContent || ''})),
    summary_text: (document.getElementById('summary') || {}).innerText || null,
    badges: document.querySelectorAll('.badge').length,
    badge_colors: [...new Set([...document.querySelectorAll('.badge')].map(b => b.className + '=' +
                   getComputedStyle(b).backgroundColor))],
  };
  const pre = document.createElement('pre');
  pre.id = '__bcfrepl_check__';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
