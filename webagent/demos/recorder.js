// webagent's recorder listeners: report what a person does on the page (clicks, double clicks, typing, keys)
// to Python.
//
// Installed as an init script, so these capture-phase listeners on `window` are registered before any of the
// page's own and run first for every event. Each report carries an observation taken right here, synchronously,
// with our own extraction (window.__webagent.observe()), while the event is being dispatched: the page's
// handlers and the browser's default action (toggling a checkbox, inserting a character) have not run yet,
// so the observation is exactly the state before the action. Reports go to Python through the exposed
// binding `__webagentRecord`; `sent` counts them so Python can wait until it has received them all.
//
// Hover: the page as it was between actions is observed once, at the first pointer movement after an action
// (`settled`). A click whose target is not in that observation was revealed while the pointer travelled (a row's
// delete button shown on :hover), so its report carries that observation too (`before_rows`) and Python puts a
// Hover before the Click. A pointer that jumps straight onto the target (a script) leaves no such trace.
(() => {
  if (window.top !== window || window.__webagentRecorder) return;  // top document only: refs are its refs

  let typing = null;  // {el, ref} of the current typing run; any other action ends it
  let settled = null;  // {snap, refs}: the page at the first pointer movement since the last action
  let stale = true;  // an action happened since `settled` was taken
  // reset(): a new episode starts; typing from the last one (even into a field the page kept) is over.
  const recorder = { sent: 0, reset: () => { typing = null; settled = null; stale = true; } };
  Object.defineProperty(window, '__webagentRecorder', { value: recorder, enumerable: false });

  const MODIFIER_KEYS = new Set(['Shift', 'Control', 'Alt', 'Meta', 'CapsLock', 'Dead', 'Unidentified']);
  const EDITING_KEYS = new Set(['Backspace', 'Delete', 'ArrowLeft', 'ArrowRight', 'Home', 'End', 'PageUp', 'PageDown']);
  // Keys that move between and step the segments of a date or time input: there they edit the value.
  const SEGMENT_KEYS = new Set([...EDITING_KEYS, 'Tab', 'ArrowUp', 'ArrowDown']);
  const FORMATTED_TYPES = new Set(['date', 'time', 'datetime-local', 'month', 'week']);

  const isMiniWoB = () => typeof window.core !== 'undefined' && typeof window.WOB_EPISODE_ID !== 'undefined';
  const episode = () => (isMiniWoB() ? window.WOB_EPISODE_ID : null);
  const isTextField = (el) =>
    el instanceof HTMLTextAreaElement || el.isContentEditable ||
    (el instanceof HTMLInputElement && !['checkbox', 'radio', 'button', 'submit', 'reset', 'image', 'file',
                                         'range', 'color'].includes(el.type));
  const isMultiLine = (el) => el instanceof HTMLTextAreaElement || el.isContentEditable;
  const isFormatted = (el) => el instanceof HTMLInputElement && FORMATTED_TYPES.has(el.type);
  const isStepped = (el) => el instanceof HTMLInputElement && el.type === 'number';

  // A key that edits the field it goes to (typing records the result) rather than doing something of its own.
  // Enter, Escape and Tab are keys of their own everywhere but in a date or time input; ArrowUp/ArrowDown move
  // the caret between lines of a multi-line field, step a date, time or number, and elsewhere (a suggestion
  // list under a text input, a listbox, the page) are keys of their own.
  function isEdit(el, key) {
    if (!(el instanceof Element) || !isTextField(el)) return false;
    if (key.length === 1 || EDITING_KEYS.has(key)) return true;
    if (isFormatted(el)) return SEGMENT_KEYS.has(key);
    return (key === 'ArrowUp' || key === 'ArrowDown') && (isMultiLine(el) || isStepped(el));
  }

  function observe() {
    const snap = window.__webagent.observe();
    return { snap, refs: new Set(snap.rows.map((row) => row[0])) };
  }

  // The ref the observation gave `el`, or null when it is not in it (zero-size, hidden, or a ref left over
  // from an earlier MiniWoB episode, which carries another episode's data-wob_eps).
  function refOf(el, refs) {
    if (!(el instanceof Element) || el.dataset === undefined || el.dataset.wob_ref === undefined) return null;
    if (isMiniWoB() && el.dataset.wob_eps !== 'e' + window.WOB_EPISODE_ID) return null;
    const ref = +el.dataset.wob_ref;
    return refs.has(ref) ? ref : null;
  }

  // The target itself when it was extracted, else its nearest extracted ancestor.
  function nearestRef(el, refs) {
    for (let node = el; node instanceof Element; node = node.parentElement) {
      const ref = refOf(node, refs);
      if (ref !== null) return ref;
    }
    return null;
  }

  // On MiniWoB only the task area counts: the instruction, reward display and START cover are not the task.
  const outsideTask = (el) => isMiniWoB() && document.getElementById('area') !== null &&
    !(el instanceof Node && document.getElementById('area').contains(el));

  function send(report) {
    recorder.sent += 1;
    report.seq = recorder.sent;
    report.doc = window.__webagent.docId;
    report.url = location.href;
    report.episode = episode();
    window.__webagentRecord(report);
  }

  function reportWithObservation(kind, el, extra, observation) {
    const { snap, refs } = observation || observe();
    const ref = nearestRef(el, refs);
    send(Object.assign({ kind, ref, rows: snap.rows, target_tag: el instanceof Element ? el.tagName.toLowerCase() : '' },
                       extra));
    settled = null;
    stale = true;
    return ref;
  }

  window.addEventListener('mousemove', () => {
    if (!stale) return;
    settled = observe();
    stale = false;
  }, true);

  window.addEventListener('mousedown', (event) => {
    if (event.button !== 0 || outsideTask(event.target)) return;
    if (typing !== null && event.target === typing.el) return;  // placing the caret inside the field being typed in
    typing = null;
    const before = settled;
    const now = observe();
    // Page coordinates, like the observation's boxes: Python looks for the leaf under the pointer when the
    // target is not a leaf (e.g. a label around a checkbox, or a tile whose text has pointer-events: none).
    const extra = { x: event.clientX + window.scrollX, y: event.clientY + window.scrollY, detail: event.detail };
    if (before !== null && nearestRef(event.target, before.refs) !== nearestRef(event.target, now.refs)) {
      extra.before_rows = before.snap.rows;  // the target was not there before the pointer came: see Hover above
    }
    reportWithObservation('click', event.target, extra, now);
  }, true);

  // The two clicks of a double click were reported as they went down; this says they were one double click.
  window.addEventListener('dblclick', (event) => {
    if (event.button !== 0 || outsideTask(event.target)) return;
    if (typing !== null && event.target === typing.el) return;  // selecting a word of the field being typed in
    typing = null;
    reportWithObservation('dblclick', event.target,
                          { x: event.clientX + window.scrollX, y: event.clientY + window.scrollY });
  }, true);

  function startTyping(el) {
    const ref = reportWithObservation('type', el, { value: el.value ?? el.textContent ?? '' });
    typing = { el, ref };
  }

  // beforeinput fires before a field's value changes, for keys, paste, cut, drop and IME alike. A line break is
  // the Enter key's own effect, reported as its Press.
  window.addEventListener('beforeinput', (event) => {
    const el = event.target;
    if (!(el instanceof Element) || outsideTask(el) || (typing !== null && typing.el === el)) return;
    if (event.inputType === 'insertLineBreak' || event.inputType === 'insertParagraph') return;
    startTyping(el);
  }, true);

  window.addEventListener('input', (event) => {
    if (typing === null || event.target !== typing.el) return;  // checkboxes and radios fire input too: clicks
    const el = typing.el;
    send({ kind: 'value', ref: typing.ref, value: el.value ?? el.textContent ?? '' });
  }, true);

  // Keys that do something other than edit text (Enter submitting a form, Escape, Tab, Space on a button...).
  window.addEventListener('keydown', (event) => {
    const el = event.target instanceof Element ? event.target : document.activeElement;
    if (MODIFIER_KEYS.has(event.key) || event.ctrlKey || event.metaKey || event.altKey || outsideTask(el)) return;
    if (event.isComposing) return;  // the key belongs to an input method's composition
    if (isEdit(el, event.key)) {
      // Stepping a number or a date/time segment changes the value without beforeinput: the key starts the typing.
      if ((isFormatted(el) || isStepped(el)) && (typing === null || typing.el !== el)) startTyping(el);
      return;
    }
    if (event.key === 'Tab' && event.shiftKey) return;  // moving the focus back: a Press cannot say it
    if (!isTextField(el) && event.key.length === 1 && event.key !== ' ') return;  // a letter typed at nothing
    typing = null;
    reportWithObservation('key', el, { key: event.key });
  }, true);

  // A <select> changed by its popup or keyboard: reported after the fact with the chosen option's label (what
  // typing into the select picks it by).
  window.addEventListener('change', (event) => {
    if (!(event.target instanceof HTMLSelectElement) || outsideTask(event.target)) return;
    typing = null;
    const option = event.target.selectedOptions[0];
    reportWithObservation('select', event.target, { value: option ? option.label : event.target.value });
  }, true);
})();
