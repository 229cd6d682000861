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
// and the result is a flat list of arrays (cheap to serialise) instead of a nested tree. Off MiniWoB pages two
// more: a box of no size is still looked into (what it holds may show), and a button or link whose inner markup
// only styles its words is one leaf with its whole text (see isAtomic).
//
// Beyond getDOMInfo, the traversal follows what the browser renders: into open shadow roots (a host's children
// are its shadow tree's, a <slot> stands for the nodes assigned to it) and into same-origin <iframe> documents
// (their boxes offset by where the frame shows them). Cross-origin frames and closed shadow roots cannot be read
// from here and are left out. Element types are checked by node type, tag name and namespace, not instanceof:
// an element of a frame is no instance of this window's classes, and a page's scripts may replace them (the
// shadow DOM polyfill of old Polymer apps, such as TodoMVC's, does).
(() => {
  if (window.__webagent) return window.__webagent;

  // What MiniWoB's getDOMInfo leaves out: its own display and the instruction. The flight tasks' wrapper shows
  // the instruction as a table (#query-wrap) beside the site's iframe, and their getDOMInfo is the iframe's, so
  // the human demos never saw the table; a step Text(Field("day")) would click its "18" instead of the calendar's.
  const SKIP_IDS_MINIWOB = new Set(['reward-display', 'sync-task-cover', 'click-canvas', 'query', 'query-wrap']);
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

  // Our own tampered tracking (clicked this episode), independent of MiniWoB's core.js, in this document and in
  // every frame document an observation enters. The first node of the composed path is the element clicked,
  // inside an open shadow root too (event.target is then its host).
  const watched = new WeakSet();
  function watchClicks(doc) {
    if (watched.has(doc)) return;
    watched.add(doc);
    doc.addEventListener('click', (event) => {
      const target = event.composedPath()[0];
      if (target && target.nodeType === 1) target.setAttribute('data-webagent_tampered', epochKey());
    }, true);
  }
  watchClicks(document);

  // The parent an element is rendered in: its slot when it is assigned to one, across a shadow root to its host.
  const flatParent = (n) => {
    if (n.assignedSlot) return n.assignedSlot;
    if (n.parentElement !== null) return n.parentElement;
    const p = n.parentNode;
    return p !== null && p.nodeType === 11 && p.host ? p.host : null;
  };
  // Whether `node` is `ancestor` or inside it, across shadow boundaries (contains() stops at them).
  const holds = (ancestor, node) => {
    for (let n = node; n; n = n.parentNode && n.parentNode.nodeType === 11 ? n.parentNode.host : n.parentNode) {
      if (n === ancestor) return true;
    }
    return false;
  };

  // The document of a same-origin <iframe>; null for a cross-origin one (its contentDocument is null) or one
  // without a body yet.
  const frameDocument = (el) => {
    const doc = el.contentDocument;
    return doc && doc.body && doc.defaultView ? doc : null;
  };

  // The element with the keyboard focus: document.activeElement stops at a shadow host or an <iframe>.
  function deepActive() {
    let active = document.activeElement;
    for (;;) {
      if (active === null) return null;
      let inner = null;
      if (active.shadowRoot) inner = active.shadowRoot.activeElement;
      else if (active.localName === 'iframe') inner = (frameDocument(active) || {}).activeElement || null;
      if (!inner || inner === active) return active;
      active = inner;
    }
  }

  const XHTML = 'http://www.w3.org/1999/xhtml';
  const isHTML = (el, name) => el.localName === name && el.namespaceURI === XHTML;

  const parseColor = (css) => {
    const nums = css && css.startsWith('rgb') ? css.match(/[\d.]+/g) : null;
    if (!nums || nums.length < 3) return [0, 0, 0, 1];
    return [nums[0] / 255, nums[1] / 255, nums[2] / 255, nums.length > 3 ? +nums[3] : 1];
  };

  // An SVG shape or text shows the colour of its fill; CSS color and background-color say nothing about it (a
  // yellow rectangle would read as black on transparent, and "How many yellow items" could not be answered).
  // MiniWoB's getDOMInfo reads CSS only, so the human demos hold black for these.
  const SVG = 'http://www.w3.org/2000/svg';
  const SVG_TEXT = new Set(['text', 'tspan', 'textPath']);
  const SVG_SHAPES = new Set(['rect', 'circle', 'ellipse', 'polygon', 'polyline', 'path', 'line']);
  const colors = (el, style) => {
    const fg = parseColor(style.color), bg = parseColor(style.backgroundColor);
    if (el.namespaceURI !== SVG || !style.fill || !style.fill.startsWith('rgb')) return [fg, bg];
    if (SVG_TEXT.has(el.localName)) return [parseColor(style.fill), bg];
    return SVG_SHAPES.has(el.localName) ? [fg, parseColor(style.fill)] : [fg, bg];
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
  function textLines(node, parentRef, depth, ctx) {
    const range = ctx.doc.createRange();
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
        ctx.out.push([ctx.counter.text--, parentRef, 't', text, null, null, '', '',
                      r.left + ctx.ox, r.top + ctx.oy, r.width, r.height,
                      [0, 0, 0, 1], [1, 1, 1, 0], false, false, true, depth]);
      }
      start = end;
      range.setEnd(node, last);
      range.setStart(node, start);
      if (guard++ > 1000) return;
    }
  }

  const NEVER_RENDERED = new Set(['script', 'style', 'template', 'noscript']);

  // The nodes `nodes` render as children, pushed onto `kids`: text with more than white space, and elements,
  // where a <slot> stands for the nodes assigned to it (or its fallback content when none are). Whether any
  // of them is an element.
  function gather(nodes, kids) {
    let elements = false;
    for (const child of nodes) {
      const type = child.nodeType;
      if (type === 3 || type === 4) {
        if (!/^\s*$/.test(child.data)) kids.push(child);
      } else if (type !== 1 || NEVER_RENDERED.has(child.localName)) {
        // comments, processing instructions; scripts and templates (some frameworks bracket every bound value
        // with <script> markers, which must not turn a label's text into loose text beside them)
      } else if (child.localName === 'slot' && typeof child.assignedNodes === 'function') {
        const assigned = child.assignedNodes();
        if (gather(assigned.length ? assigned : child.childNodes, kids)) elements = true;
      } else {
        kids.push(child);
        elements = true;
      }
    }
    return elements;
  }

  // A same-origin frame's body, visited as the frame element's child in the frame's own window and offsets.
  function visitFrame(frame, doc, rect, style, ref, depth, ctx) {
    const saved = [ctx.doc, ctx.win, ctx.ox, ctx.oy];
    ctx.doc = doc;
    ctx.win = doc.defaultView;
    ctx.ox += rect.left + frame.clientLeft + parseFloat(style.paddingLeft);
    ctx.oy += rect.top + frame.clientTop + parseFloat(style.paddingTop);
    watchClicks(doc);
    try {
      return visit(doc.body, ref, depth + 1, ctx);
    } finally {
      [ctx.doc, ctx.win, ctx.ox, ctx.oy] = saved;
    }
  }

  // Row layout (keep in sync with page.py): ref, parent, tag, text, value, checked, id, classes,
  // left, top, width, height, fg, bg, focused, tampered, is_leaf, depth
  function visit(el, parentRef, depth, ctx) {
    if (ctx.wob && SKIP_IDS_MINIWOB.has(el.id)) return false;
    const rect = el.getBoundingClientRect();
    // A box of no size shows nothing itself, but off MiniWoB (whose getDOMInfo skips it, subtree and all) what
    // it holds may still show: a zero-height wrapper around an absolutely positioned checkbox renders that
    // checkbox, unless the wrapper clips its overflow or is not displayed.
    const empty = rect.width === 0 || rect.height === 0;
    if (empty && ctx.wob) return false;
    const win = ctx.win;
    const style = win.getComputedStyle(el);
    if (style.visibility !== 'visible') return false;
    if (empty && (style.display === 'none' || style.overflowX !== 'visible' || style.overflowY !== 'visible')) {
      return false;
    }
    const start = ctx.out.length;
    const ref = assignRef(el, ctx.wob, ctx.eps, ctx.seen);
    ctx.seen.add(ref);
    state.byRef.set(ref, el);

    let tag = el.tagName.toLowerCase(), value = null, checked = null;
    if (isHTML(el, 'input')) {
      tag += '_' + el.type;
      if (el.type === 'checkbox' || el.type === 'radio') checked = el.checked; else value = el.value;
    } else if (isHTML(el, 'textarea') || isHTML(el, 'select')) {
      value = el.value;
    }
    const tampered = el.getAttribute('data-webagent_tampered') === ctx.eps ||
                     (ctx.wob && el.dataset.tampered === ctx.eps);
    const row = [ref, parentRef, tag, '', value, checked, el.id || '',
                 typeof el.className === 'string' ? el.className : (el.getAttribute('class') || ''),
                 rect.left + ctx.ox, rect.top + ctx.oy, rect.width, rect.height,
                 ...colors(el, style), el === ctx.active, tampered, true, depth];
    ctx.out.push(row);

    const doc = tag === 'iframe' ? frameDocument(el) : null;
    if (doc !== null) {
      if (empty) return dropRow(ctx, start, ref);
      row[16] = !visitFrame(el, doc, rect, style, ref, depth, ctx);
      return true;
    }
    if (!ctx.wob && !empty && isAtomic(el)) {
      row[3] = (el.innerText || '').replace(/\s+/g, ' ').trim();
      return true;
    }
    const kids = [];
    if (!gather(el.shadowRoot ? el.shadowRoot.childNodes : el.childNodes, kids)) {
      if (empty) return dropRow(ctx, start, ref);
      row[3] = joinedText(kids);
      return true;
    }
    let hasChildren = false, shownElements = false;
    for (const child of kids) {
      if (child.nodeType !== 1) {
        const before = ctx.out.length;
        textLines(child, ref, depth + 1, ctx);
        hasChildren = hasChildren || ctx.out.length > before;
      } else if (visit(child, ref, depth + 1, ctx)) {
        hasChildren = shownElements = true;
      }
    }
    if (empty && !hasChildren) return dropRow(ctx, start, ref);
    if (hasChildren && !shownElements) {
      // Only text showed (its element children rendered nothing, such as an accordion header's empty icon): one
      // leaf holding that text, as the demo importer reads such an element (miniwob_dom) and as a person sees it.
      ctx.out.length = start + 1;
      row[3] = joinedText(kids);
      return true;
    }
    row[16] = !hasChildren;
    return true;
  }

  // A button or link is one thing to click, whatever markup styles its words: "Clear completed (<span>1</span>)"
  // is one target with its whole text, not a count to click beside two loose pieces of text. So off MiniWoB
  // (getDOMInfo splits them) a button, link or summary, or an element with such a role, is observed as one leaf
  // with its rendered text when what it holds is only that markup: no control, and no element with an id or a
  // class. Named parts (a sender and a subject in a row, an icon) stay targets of their own, as a page that names
  // them means them to be seen.
  const ATOMIC_TAGS = new Set(['button', 'a', 'summary']);
  const ATOMIC_ROLES = new Set(['button', 'link', 'menuitem', 'tab', 'option']);
  const NOT_JUST_MARKUP = 'input, select, textarea, button, a, iframe, object, embed, [contenteditable], [role], ' +
                          '[id], [class]';
  function isAtomic(el) {
    if (el.shadowRoot || el.namespaceURI !== 'http://www.w3.org/1999/xhtml') return false;
    if (!ATOMIC_TAGS.has(el.localName) && !ATOMIC_ROLES.has(el.getAttribute('role'))) return false;
    return el.firstElementChild !== null && el.querySelector(NOT_JUST_MARKUP) === null;
  }

  // The text an element shows as one leaf: its text children's, trimmed and joined as getDOMInfo joins them.
  function joinedText(kids) {
    return kids.filter((k) => k.nodeType !== 1).map((t) => t.data.trim()).join(' ');
  }

  // Take back an element of no size whose subtree showed nothing: it was never on the page.
  function dropRow(ctx, start, ref) {
    ctx.out.length = start;
    ctx.seen.delete(ref);
    state.byRef.delete(ref);
    return false;
  }

  function miniwobStatus() {
    if (!isMiniWoB()) return null;
    return { done: !!window.WOB_DONE_GLOBAL, raw_reward: +window.WOB_RAW_REWARD_GLOBAL,
             reason: window.WOB_REWARD_REASON == null ? '' : String(window.WOB_REWARD_REASON),
             episode: window.WOB_EPISODE_ID, ready: window.WOB_TASK_READY !== false };
  }

  function observe() {
    const wob = isMiniWoB();
    // doc, win: the document being visited and its window; ox, oy: where that document's viewport origin is on
    // the page (the top document's: its scroll offset)
    const ctx = { wob, eps: epochKey(), seen: new Set(), out: [], counter: { text: -1 }, active: deepActive(),
                  doc: document, win: window, ox: window.scrollX, oy: window.scrollY };
    state.byRef = new Map();
    state.epoch = ctx.eps;
    if (document.body) visit(document.body, null, 1, ctx);
    return { doc: DOC_ID, url: location.href, rows: ctx.out, miniwob: miniwobStatus(), leaving };
  }

  // The same observation as one JSON string: Playwright's own value serialisation (in the page, in its driver
  // and in Python, value by value) costs ~3 ms per observation of a few hundred rows; a string crosses for free.
  const observeJSON = () => JSON.stringify(observe());

  // Where the document `el` is in shows on the page: its window, and for an element of a same-origin frame, the
  // frames it is shown through (innermost first), each with the offset of its content from its own window's
  // viewport; `ox`, `oy`: the offset of the element's viewport from this window's. Null when a frame on the way
  // is gone.
  function viewOf(el) {
    const win = el.ownerDocument.defaultView;
    if (win === null) return null;
    const frames = [];
    let ox = 0, oy = 0;
    for (let w = win; w !== window; w = w.parent) {
      const frame = w.frameElement, outer = w.parent;
      if (frame === null || outer === w || !frame.isConnected) return null;
      const r = frame.getBoundingClientRect(), style = outer.getComputedStyle(frame);
      const dx = r.left + frame.clientLeft + parseFloat(style.paddingLeft);
      const dy = r.top + frame.clientTop + parseFloat(style.paddingTop);
      frames.push({ frame, win: outer, dx, dy });
      ox += dx;
      oy += dy;
    }
    return { win, body: el.ownerDocument.body, frames, ox, oy };
  }

  // The element at (x, y) (viewport coordinates of `el`'s window) in `el`'s tree: its shadow root's, else its
  // document's. By the browser's own functions, taken before the page's scripts run: a polyfill may replace
  // them with ones that answer its own wrapper objects, not the nodes observed (old Polymer's shadow DOM
  // polyfill does). They apply to a frame's documents too.
  const DOC_HIT = Document.prototype.elementFromPoint;
  const SHADOW_HIT = typeof ShadowRoot === 'function' ? ShadowRoot.prototype.elementFromPoint : null;
  function hitAt(el, x, y) {
    const root = el.getRootNode();
    if (root.nodeType === 11 && SHADOW_HIT !== null) return SHADOW_HIT.call(root, x, y);
    return DOC_HIT.call(root.nodeType === 9 ? root : el.ownerDocument, x, y);
  }

  // What a real click at (x, y) (viewport coordinates of `el`'s window) reaches, by the element the browser
  // hit-tests there (hitAt): 2 when `el` or inside it (a point in a shadow tree hit-tests to its host, which
  // `el` then holds), or inside a <label> of `el` (clicking it activates `el`); 1 when an ancestor of `el`,
  // which happens where `el` itself takes no click (pointer-events none, an SVG shape's empty corner) and is
  // still no other element's cover; 0 when something else, or nothing, is there.
  function reach(el, x, y) {
    const hit = hitAt(el, x, y);
    if (hit === null) return 0;
    if (hit === el || el.contains(hit)) return 2;
    const label = hit.closest('label');
    if (label !== null && label.control === el) return 2;
    return holds(hit, el) ? 1 : 0;
  }

  // reach(), where the point must also reach each frame `el` is shown through (something on the page above it
  // may cover the frame).
  function reachShown(el, x, y, view) {
    const reached = reach(el, x, y);
    if (reached === 0) return 0;
    for (const { frame, dx, dy } of view.frames) {
      x += dx;
      y += dy;
      if (reach(frame, x, y) !== 2) return 0;
    }
    return reached;
  }

  // Whether (x, y) (viewport coordinates of `el`'s window) is inside that window and each one above it.
  function inWindows(x, y, view) {
    if (x < 0 || y < 0 || x >= view.win.innerWidth || y >= view.win.innerHeight) return false;
    for (const { win, dx, dy } of view.frames) {
      x += dx;
      y += dy;
      if (x < 0 || y < 0 || x >= win.innerWidth || y >= win.innerHeight) return false;
    }
    return true;
  }

  // The ancestors of `el` that clip it (overflow other than visible), up to its document's body.
  function clippers(el, view) {
    const out = [];
    for (let a = flatParent(el); a !== null && a !== view.body; a = flatParent(a)) {
      const style = view.win.getComputedStyle(a);
      if (style.overflowX !== 'visible' || style.overflowY !== 'visible') out.push(a);
    }
    return out;
  }

  // The part of `el`'s box (viewport coordinates) inside its window and inside every ancestor that clips it.
  function visibleBox(el, r, view) {
    let left = Math.max(r.left, 0), top = Math.max(r.top, 0);
    let right = Math.min(r.right, view.win.innerWidth), bottom = Math.min(r.bottom, view.win.innerHeight);
    for (const a of clippers(el, view)) {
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
  function clickPoint(el, r, view) {
    const cx = r.left + r.width / 2, cy = r.top + r.height / 2;
    const centre = reachShown(el, cx, cy, view);
    if (centre === 2 || (centre === 1 && view.win.getComputedStyle(el).pointerEvents === 'none')) return [cx, cy];
    const box = visibleBox(el, r, view);
    if (box === null) return null;
    const points = [];
    for (const x of axis(box.left, box.right)) for (const y of axis(box.top, box.bottom)) points.push([x, y]);
    points.sort((a, b) => Math.hypot(a[0] - cx, a[1] - cy) - Math.hypot(b[0] - cx, b[1] - cy));
    let through = centre === 1 ? [cx, cy] : null;  // failing a point on `el` itself, the nearest through it
    for (const [x, y] of points) {
      const reached = reachShown(el, x, y, view);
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

  // Focus `el` with the focus() a script would call, no click: then keys go where they would after a click
  // on it. That is `el` (or an element it hands the focus to, as a host with delegatesFocus does), else the
  // nearest ancestor that takes the focus, else the body (whatever had the focus loses it).
  function focusFor(el) {
    const before = deepActive();
    if (before !== null && before !== el && typeof before.blur === 'function') before.blur();
    for (let a = el; a !== null; a = flatParent(a)) {
      if (typeof a.focus === 'function') a.focus();
      const active = deepActive();
      if (active !== null && holds(a, active)) return;
    }
  }

  // Focus `el` and select its content, so typed keys replace it. A <select> only takes the focus: the keys
  // that follow pick an option by its label (the browser's type-ahead).
  function focusToType(el, win) {
    el.focus();
    if (isHTML(el, 'select')) return;
    if (typeof el.select === 'function') {
      el.select();
      return;
    }
    const range = el.ownerDocument.createRange();
    range.selectNodeContents(el);
    const sel = win.getSelection();
    sel.removeAllRanges();
    sel.addRange(range);
  }

  // Find the element behind `ref` from the last observation, scroll it into view, and get it ready for the
  // input `mode` names:
  // - 'click' (a click, a double click or a hover): a point a real mouse event must land on (viewport
  //   coordinates of this window) that hit-tests to it, or status 'covered';
  // - 'type': focus it and select its content (typed keys then replace it), in this same call, which saves two
  //   round trips (a mouse click and a Ctrl+A) per Type;
  // - 'focus': focus it without a click (focusFor), for a key press.
  // Typing and pressing count as touching the element, as a click does.
  function locate(ref, doc, mode) {
    if (doc !== DOC_ID) return { status: 'navigated' };
    if (state.epoch !== epochKey()) return { status: 'stale', why: 'a new episode started since it was observed' };
    const el = state.byRef.get(ref);
    if (el === undefined) return { status: 'stale', why: 'not in the last observation' };
    let view = el.isConnected ? viewOf(el) : null;
    if (view === null) return { status: 'detached' };
    let r = el.getBoundingClientRect();
    if (r.width === 0 || r.height === 0) return { status: 'stale', why: 'no longer visible (zero size)' };
    // Scroll when the centre is outside the window, or hidden there by a scrolled container (MiniWoB's task
    // area scrolls: a tweet below its fold is inside the window but clipped, and a click there hits the page).
    const hidden = () => {
      const x = r.left + r.width / 2, y = r.top + r.height / 2;
      if (!inWindows(x, y, view)) return true;
      for (const a of clippers(el, view)) {
        const c = a.getBoundingClientRect();  // a clipping ancestor: the centre must lie inside it
        if (x < c.left || x >= c.right || y < c.top || y >= c.bottom) return true;
      }
      return false;
    };
    const scroll = () => {  // (scrolls the frames above it too, which moves where its window shows)
      el.scrollIntoView({ block: 'center', inline: 'center', behavior: 'instant' });
      r = el.getBoundingClientRect();
      view = viewOf(el) || view;
    };
    let scrolled = hidden();
    if (scrolled) scroll();
    if (mode === 'type' || mode === 'focus') {
      const win = view.win;
      const typeable = isHTML(el, 'input') || isHTML(el, 'textarea') || isHTML(el, 'select') || el.isContentEditable;
      if (mode === 'type' && !typeable) return { status: 'not_typeable', tag: el.tagName.toLowerCase() };
      if (mode === 'type') focusToType(el, win); else focusFor(el);
      el.setAttribute('data-webagent_tampered', epochKey());
      return { status: 'ok', x: r.left + r.width / 2 + view.ox, y: r.top + r.height / 2 + view.oy };
    }
    let point = clickPoint(el, r, view);
    if (point === null && !scrolled) {  // centred in the window, what covers it now (a sticky header) may not
      scrolled = true;
      scroll();
      point = clickPoint(el, r, view);
    }
    if (point === null) {  // say what is on top where it shows, or that none of it is in view
      const box = visibleBox(el, r, view);
      const on = box && hitAt(el, (box.left + box.right) / 2, (box.top + box.bottom) / 2);
      return { status: 'covered', by: on ? describe(on) : null };
    }
    return { status: 'ok', x: point[0] + view.ox, y: point[1] + view.oy };
  }

  // Frozen: a page's scripts cannot swap the functions observing and acting go through.
  const api = Object.freeze({ observe, observeJSON, locate, miniwobStatus, docId: DOC_ID });
  Object.defineProperty(window, '__webagent', { value: api, enumerable: false });
  return api;
})()
