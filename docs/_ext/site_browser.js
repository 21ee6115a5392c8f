// Run in each page by site_browser.py once MathJax is done: the page's formula, image and layout
// problems, one string each.
async () => {
  const out = [];
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
    await MathJax.startup.promise;
  }
  const maths = document.querySelectorAll('.math');
  let raw = 0;
  for (const el of maths) { if (!el.querySelector('mjx-container')) raw += 1; }
  if (raw) out.push(`${raw} of ${maths.length} formulas not typeset (raw TeX shown)`);
  const errs = document.querySelectorAll('mjx-merror');
  for (const e of errs) out.push(`MathJax could not parse a formula: ${(e.getAttribute('data-mjx-error') || e.textContent).slice(0, 120)}`);
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  const skip = (n) => n.parentElement && n.parentElement.closest('pre, code, .highlight, textarea, script, style, mjx-container');
  let n, leaks = 0, first = '';
  while ((n = walker.nextNode())) {
    if (skip(n)) continue;
    const m = n.textContent.match(/\\\(|\\\[|\\begin\{/);
    if (m) { leaks += 1; if (!first) first = n.textContent.trim().slice(0, 80); }
  }
  if (leaks) out.push(`${leaks} text nodes with TeX delimiters outside code, first: ${JSON.stringify(first)}`);
  for (const div of document.querySelectorAll('div.math')) {
    const eqno = div.querySelector('.eqno');
    const box = div.querySelector('mjx-container');
    if (!eqno || !box) continue;
    const a = eqno.getBoundingClientRect();
    const inner = (box.querySelector('mjx-math') || box).getBoundingClientRect();
    const clip = box.getBoundingClientRect();  // what of the formula shows (a wide one scrolls)
    const b = {left: Math.max(inner.left, clip.left), right: Math.min(inner.right, clip.right),
               top: inner.top, bottom: inner.bottom};
    const overlap = Math.min(a.right, b.right) - Math.max(a.left, b.left);
    const vertical = Math.min(a.bottom, b.bottom) - Math.max(a.top, b.top);
    if (overlap > 1 && vertical > 1) out.push(`equation ${eqno.textContent.replace('\u00b6', '').trim()} overlaps its formula by ${overlap.toFixed(0)} px`);
  }
  for (const box of document.querySelectorAll('div.math > mjx-container')) {
    if (box.scrollWidth > box.clientWidth + 1) {
      const no = box.parentElement.querySelector('.eqno');
      out.push(`formula ${no ? no.textContent.replace('\u00b6', '').trim() + ' ' : ''}is ${box.scrollWidth - box.clientWidth} px wider than its column (a reader must scroll)`);
    }
  }
  for (const img of document.images) {
    if (!img.complete || img.naturalWidth === 0) out.push(`image not decoded: ${img.getAttribute('src')}`);
  }
  return out;
}
