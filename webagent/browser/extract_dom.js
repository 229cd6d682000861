// webagent's in-page helper: DOM extraction and element lookup for actions.
//
// Installed once per document as window.__webagent (an init script, so it exists before the page's own
// scripts run and our click listener sees every click). The file is a single expression so Python can also
// evaluate it directly on a document that missed the init script.
//
// Extraction follows MiniWoB's core.getDOMInfo so refs, tags and text agree with it on MiniWoB pages:
// same traversal order, same ref counter (core.nextRefCode) and data-wob_ref / data-wob_eps attributes, same
// splitting of mixed text into per-line "t" pseudo-elements with negative refs. Differences, on purpose:
// elements with visibility hidden/collapse are skipped (with their subtree), boxes are page coordinates
// (viewport + scroll), text refs restart at -1 on every observation (so one page state has one numbering),
// and the result is a flat list of arrays (cheap to serialise) instead of a nested tree.
(() => {
  if (window.__webagent) return window.__webagent;

  const SKIP_IDS_MINIWOB = new Set(['reward-display', 'sync-task-cover', 'click-canvas', 'query']);
  const DOC_ID = Math.random().toString(36).slice(2) + Date.now().toString(36);
  const state = { nextRef: 1, byRef: new Map(), epoch: null };

  const isMiniWoB = () =>
    typeof window.core !== 'undefined' && typeof window.core.nextRefCode === 'number' &&
    typeof window.WOB_EPISODE_ID !== 'undefined';

  // "Episode" key for tampered marks and ref validity: MiniWoB's episode id, else the document's lifetime.
  const epochKey = () => (isMiniWoB() ? 'e' + window.WOB_EPISODE_ID : 'p');

  // The URL of a navigation to another document that this one has started, from the Navigation API's navigate
  // event (it fires as a link click or a script starts one, before the click's input event is acknowledged):
  // an observation taken meanwhile may be of a page about to go, so the runtime waits for it (see drivers.py).
  // Same-document navigations (a #hash link, pushState) and downloads leave this document where it is.
  let leaving = null;
  if (window.navigation && typeof window.navigation.addEventListener === 'function') {
    window.navigation.addEventListener('navigate', (event) => {
      if (event.destination.sameDocument || event.downloadRequest !== null) return;
      leaving = event.destination.url;
      queueMicrotask(() => { if (event.defaultPrevented) leaving = null; });  // the page's scripts cancelled it
    });
  }

  // Our own tampered tracking (clicked this episode), independent of MiniWoB's core.js.
  document.addEventListener('click', (event) => {
    const target = event.target;
    if (target instanceof Element) target.setAttribute('data-webagent_tampered', epochKey());
  }, true);

  const parseColor = (css) => {
    const nums = css && css.startsWith('rgb') ? css.match(/[\d.]+/g) : null;
    if (!nums || nums.length < 3) return [0, 0, 0, 1];
    return [nums[0] / 255, nums[1] / 255, nums[2] / 255, nums.length > 3 ? +nums[3] : 1];
  };

  function assignRef(el, wob, eps, seen) {
    if (wob) {  // exactly core.getDOMInfo's rule, sharing its counter
      if (el.dataset.wob_ref !== undefined && el.dataset.wob_eps === eps) return +el.dataset.wob_ref;
      const ref = window.core.nextRefCode++;
      el.dataset.wob_ref = ref;
      el.dataset.wob_eps = eps;
      return ref;
    }
    if (el.dataset.wob_ref !== undefined) {
      const ref = +el.dataset.wob_ref;
      if (!seen.has(ref)) return ref;  // a cloned node carries a copy of its original's ref: give it a new one
    }
    const ref = state.nextRef++;
    el.dataset.wob_ref = ref;
    return ref;
  }

  // Split a text node into one pseudo-element per line box (the same binary search as getDOMInfo).
  function textLines(node, parentRef, depth, out, counter) {
    const range = document.createRange();
    range.selectNodeContents(node);
    const last = range.endOffset;
    let start = range.startOffset, guard = 0;
    while (start < last) {
      let lo = start + 1, hi = last;
      const n = range.getClientRects().length;
      let end = Math.floor((lo * (n - 1) + hi) / n);
      while (lo <= hi) {
        range.setEnd(node, end);
        if (range.getClientRects().length === 1) {
          lo = end + 1;
          end = Math.min(lo + 5, Math.floor((lo + hi) / 2));
        } else {
          hi = end - 1;
          end = Math.max(hi - 5, Math.floor((lo + hi) / 2));
        }
        if (guard++ > 1000) return;
      }
      range.setEnd(node, end);
      const rects = range.getClientRects();
      if (rects.length !== 1) return;
      const r = rects[0], text = node.data.substring(start, end).trim();
      if (r.width > 0 && r.height > 0 && text) {
        out.push([counter.text--, parentRef, 't', text, null, null, '', '',
                  r.left + window.scrollX, r.top + window.scrollY, r.width, r.height,
                  [0, 0, 0, 1], [1, 1, 1, 0], false, false, true, depth]);
      }
      start = end;
      range.setEnd(node, last);
      range.setStart(node, start);
      if (guard++ > 1000) return;
    }
  }

  // Row layout (keep in sync with page.py): ref, parent, tag, text, value, checked, id, classes,
  // left, top, width, height, fg, bg, focused, tampered, is_leaf, depth
  function visit(el, parentRef, depth, ctx) {
    if (ctx.wob && SKIP_IDS_MINIWOB.has(el.id)) return false;
    const rect = el.getBoundingClientRect();
    if (rect.width === 0 || rect.height === 0) return false;
    const style = window.getComputedStyle(el);
    if (style.visibility !== 'visible') return false;
    const ref = assignRef(el, ctx.wob, ctx.eps, ctx.seen);
    ctx.seen.add(ref);
    state.byRef.set(ref, el);

    let tag = el.tagName.toLowerCase(), value = null, checked = null;
    if (el instanceof HTMLInputElement) {
      tag += '_' + el.type;
      if (el.type === 'checkbox' || el.type === 'radio') checked = el.checked; else value = el.value;
    } else if (el instanceof HTMLTextAreaElement || el instanceof HTMLSelectElement) {
      value = el.value;
    }
    const tampered = el.getAttribute('data-webagent_tampered') === ctx.eps ||
                     (ctx.wob && el.dataset.tampered === ctx.eps);
    const row = [ref, parentRef, tag, '', value, checked, el.id || '',
                 typeof el.className === 'string' ? el.className : (el.getAttribute('class') || ''),
                 rect.left + window.scrollX, rect.top + window.scrollY, rect.width, rect.height,
                 parseColor(style.color), parseColor(style.backgroundColor),
                 document.activeElement === el, tampered, true, depth];
    ctx.out.push(row);

    const kids = [];
    let textOnly = true;
    for (const child of el.childNodes) {
      if (child instanceof Text) {
        if (!/^\s*$/.test(child.data)) kids.push(child);
      } else if (child instanceof Element) {
        kids.push(child);
        textOnly = false;
      }
    }
    if (textOnly) {
      row[3] = kids.map((t) => t.data.trim()).join(' ');
      return true;
    }
    let hasChildren = false;
    for (const child of kids) {
      if (child instanceof Text) {
        const before = ctx.out.length;
        textLines(child, ref, depth + 1, ctx.out, ctx.counter);
        hasChildren = hasChildren || ctx.out.length > before;
      } else if (visit(child, ref, depth + 1, ctx)) {
        hasChildren = true;
      }
    }
    row[16] = !hasChildren;
    return true;
  }

  function miniwobStatus() {
    if (!isMiniWoB()) return null;
    return { done: !!window.WOB_DONE_GLOBAL, raw_reward: +window.WOB_RAW_REWARD_GLOBAL,
             reason: window.WOB_REWARD_REASON == null ? '' : String(window.WOB_REWARD_REASON),
             episode: window.WOB_EPISODE_ID, ready: window.WOB_TASK_READY !== false };
  }

  function observe() {
    const wob = isMiniWoB();
    const ctx = { wob, eps: epochKey(), seen: new Set(), out: [], counter: { text: -1 } };
    state.byRef = new Map();
    state.epoch = ctx.eps;
    if (document.body) visit(document.body, null, 1, ctx);
    return { doc: DOC_ID, url: location.href, rows: ctx.out, miniwob: miniwobStatus(), leaving };
  }

  // The same observation as one JSON string: Playwright's own value serialisation (in the page, in its driver
  // and in Python, value by value) costs ~3 ms per observation of a few hundred rows; a string crosses for free.
  const observeJSON = () => JSON.stringify(observe());

  // What a real click at (x, y) (viewport coordinates) reaches, by the element the browser hit-tests there:
  // 2 when `el` or inside it (a point in a shadow tree hit-tests to its host, which `el` then holds), or inside a
  // <label> of `el` (clicking it activates `el`); 1 when an ancestor of `el`, which happens where `el` itself
  // takes no click (pointer-events none, an SVG shape's empty corner) and is still no other element's cover;
  // 0 when something else, or nothing, is there.
  function reach(el, x, y) {
    const hit = document.elementFromPoint(x, y);
    if (hit === null) return 0;
    if (hit === el || el.contains(hit)) return 2;
    const label = hit.closest('label');
    if (label !== null && label.control === el) return 2;
    return hit.contains(el) ? 1 : 0;
  }

  // The part of `el`'s box (viewport coordinates) inside the window and inside every ancestor that clips it.
  function visibleBox(el, r) {
    let left = Math.max(r.left, 0), top = Math.max(r.top, 0);
    let right = Math.min(r.right, window.innerWidth), bottom = Math.min(r.bottom, window.innerHeight);
    for (let a = el.parentElement; a !== null && a !== document.body; a = a.parentElement) {
      const style = getComputedStyle(a);
      if (style.overflowX === 'visible' && style.overflowY === 'visible') continue;
      const c = a.getBoundingClientRect();
      left = Math.max(left, c.left); top = Math.max(top, c.top);
      right = Math.min(right, c.right); bottom = Math.min(bottom, c.bottom);
    }
    return right > left && bottom > top ? { left, top, right, bottom } : null;
  }

  // Where a click on `el` lands on `el`: its centre when that hit-tests to it (the usual case, one test), else
  // the point nearest the centre, on a grid over its visible part, that does; null when other elements cover
  // every one of those points, or none of it is in view.
  const GRID_MAX = 10, GRID_STEP_PX = 6;
  function axis(lo, hi) {
    const n = Math.min(GRID_MAX, Math.max(1, Math.ceil((hi - lo) / GRID_STEP_PX)));
    const out = [];
    for (let i = 0; i < n; i++) out.push(lo + (i + 0.5) * (hi - lo) / n);
    if (hi - lo > 2) out.push(lo + 1, hi - 1);  // a sliver along an edge is still a place to click
    return out;
  }
  function clickPoint(el, r) {
    const cx = r.left + r.width / 2, cy = r.top + r.height / 2;
    const centre = reach(el, cx, cy);
    if (centre === 2 || (centre === 1 && getComputedStyle(el).pointerEvents === 'none')) return [cx, cy];
    const box = visibleBox(el, r);
    if (box === null) return null;
    const points = [];
    for (const x of axis(box.left, box.right)) for (const y of axis(box.top, box.bottom)) points.push([x, y]);
    points.sort((a, b) => Math.hypot(a[0] - cx, a[1] - cy) - Math.hypot(b[0] - cx, b[1] - cy));
    let through = centre === 1 ? [cx, cy] : null;  // failing a point on `el` itself, the nearest through it
    for (const [x, y] of points) {
      const reached = reach(el, x, y);
      if (reached === 2) return [x, y];
      if (reached === 1 && through === null) through = [x, y];
    }
    return through;
  }

  const describe = (node) => {
    if (node === null) return 'nothing';
    const classes = typeof node.className === 'string' ? node.className.trim().split(/\s+/).filter(Boolean) : [];
    return '<' + node.tagName.toLowerCase() + '>' + (node.id ? '#' + node.id : '') +
      classes.map((c) => '.' + c).join('');
  };

  // Find the element behind `ref` from the last observation, scroll it into view, and return where a real mouse
  // click on it must land (viewport coordinates): a point that hit-tests to it, or status 'covered'.
  function locate(ref, doc, forTyping) {
    if (doc !== DOC_ID) return { status: 'navigated' };
    if (state.epoch !== epochKey()) return { status: 'stale', why: 'a new episode started since it was observed' };
    const el = state.byRef.get(ref);
    if (el === undefined) return { status: 'stale', why: 'not in the last observation' };
    if (!el.isConnected) return { status: 'detached' };
    let r = el.getBoundingClientRect();
    if (r.width === 0 || r.height === 0) return { status: 'stale', why: 'no longer visible (zero size)' };
    // Scroll when the centre is outside the window, or hidden there by a scrolled container (MiniWoB's task
    // area scrolls: a tweet below its fold is inside the window but clipped, and a click there hits the page).
    const hidden = (box) => {
      const x = box.left + box.width / 2, y = box.top + box.height / 2;
      if (x < 0 || y < 0 || x >= window.innerWidth || y >= window.innerHeight) return true;
      for (let a = el.parentElement; a !== null && a !== document.body; a = a.parentElement) {
        const style = getComputedStyle(a);
        if (style.overflowX === 'visible' && style.overflowY === 'visible') continue;
        const c = a.getBoundingClientRect();  // a clipping ancestor: the centre must lie inside it
        if (x < c.left || x >= c.right || y < c.top || y >= c.bottom) return true;
      }
      return false;
    };
    const scroll = () => {
      el.scrollIntoView({ block: 'center', inline: 'center', behavior: 'instant' });
      r = el.getBoundingClientRect();
    };
    let scrolled = hidden(r);
    if (scrolled) scroll();
    const typeable = el instanceof HTMLInputElement || el instanceof HTMLTextAreaElement ||
                     el instanceof HTMLSelectElement || el.isContentEditable;
    if (forTyping && !typeable) return { status: 'not_typeable', tag: el.tagName.toLowerCase() };
    if (forTyping) {
      // Focus and select-all here, in the same call, so typing replaces the content: this saves two round
      // trips (a mouse click and a Ctrl+A) per Type. The element counts as touched, like a click. A <select>
      // only takes the focus: the keys that follow pick an option by its label (the browser's type-ahead).
      el.focus();
      if (el instanceof HTMLSelectElement) {
        // no text to select
      } else if (typeof el.select === 'function') {
        el.select();
      } else {
        const range = document.createRange(); range.selectNodeContents(el);
        const sel = window.getSelection(); sel.removeAllRanges(); sel.addRange(range);
      }
      el.setAttribute('data-webagent_tampered', epochKey());
      return { status: 'ok', x: r.left + r.width / 2, y: r.top + r.height / 2 };
    }
    let point = clickPoint(el, r);
    if (point === null && !scrolled) {  // centred in the window, what covers it now (a sticky header) may not
      scrolled = true;
      scroll();
      point = clickPoint(el, r);
    }
    if (point === null) {  // say what is on top where it shows, or that none of it is in view
      const box = visibleBox(el, r);
      const on = box && document.elementFromPoint((box.left + box.right) / 2, (box.top + box.bottom) / 2);
      return { status: 'covered', by: on ? describe(on) : null };
    }
    return { status: 'ok', x: point[0], y: point[1] };
  }

  // Frozen: a page's scripts cannot swap the functions observing and acting go through.
  const api = Object.freeze({ observe, observeJSON, locate, miniwobStatus, docId: DOC_ID });
  Object.defineProperty(window, '__webagent', { value: api, enumerable: false });
  return api;
})()
