// Webmail demo: a seeded inbox, three views (inbox, message, compose) and window.webmail for checking success.
// No timers, animations or network: every view is rendered synchronously, so an agent never has to wait.
"use strict";

(function () {
  const TASKS = ["forward", "reply", "delete", "star"];
  const INBOX_MIN = 3;
  const INBOX_MAX = 6;
  const SNIPPET_CHARS = 44;
  // Salts keep the inbox draw and the goal draw of one seed independent of each other.
  const INBOX_SALT = 0x1b873593;
  const GOAL_SALT = 0x5bd1e995;

  // ---------- seeded randomness (mulberry32: tiny, fast and identical in every browser) ----------

  function mulberry32(seed) {
    let a = seed >>> 0;
    return function () {
      a = (a + 0x6d2b79f5) >>> 0;
      let t = a;
      t = Math.imul(t ^ (t >>> 15), t | 1);
      t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
      return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
    };
  }

  function randInt(rng, lo, hi) {
    return lo + Math.floor(rng() * (hi - lo + 1));
  }

  function pick(rng, items) {
    return items[Math.floor(rng() * items.length)];
  }

  // k distinct items, in draw order (a partial Fisher-Yates shuffle of a copy).
  function sample(rng, items, k) {
    const pool = items.slice();
    for (let i = 0; i < k; i++) {
      const j = i + Math.floor(rng() * (pool.length - i));
      [pool[i], pool[j]] = [pool[j], pool[i]];
    }
    return pool.slice(0, k);
  }

  // ---------- page parameters ----------

  function readParams(search) {
    const query = new URLSearchParams(search);
    const rawSeed = query.get("seed");
    const split = query.get("split") ?? "train";
    if (split !== "train" && split !== "test") {
      return { seed: null, split: "train", error: `Invalid ?split=${split} (expected train or test)` };
    }
    if (rawSeed === null) return { seed: null, split, error: null };
    if (!/^-?\d+$/.test(rawSeed.trim()) || !Number.isSafeInteger(Number(rawSeed))) {
      return { seed: null, split, error: `Invalid ?seed=${rawSeed} (expected an integer)` };
    }
    return { seed: Number(rawSeed), split, error: null };
  }

  function namesOf(split) {
    return split === "test" ? TEST_NAMES : TRAIN_NAMES;
  }

  // ---------- inbox generation ----------

  function formatTime(minutesOfDay) {
    const hours24 = Math.floor(minutesOfDay / 60);
    const minutes = String(minutesOfDay % 60).padStart(2, "0");
    const hours12 = ((hours24 + 11) % 12) + 1;
    return `${hours12}:${minutes} ${hours24 < 12 ? "AM" : "PM"}`;
  }

  function makeEmail(id, sender, topic, greeting, signoff, minutesOfDay) {
    return {
      id,
      sender,
      subject: topic.subject,
      body: `${greeting}\n\n${topic.text}\n\n${signoff}\n${sender}`,
      time: formatTime(minutesOfDay),
      starred: false,
    };
  }

  // Newest first; each older email arrived 4-95 minutes before the one above it.
  function generateInbox(seed, split) {
    const rng = mulberry32((seed ^ INBOX_SALT) >>> 0);
    const count = randInt(rng, INBOX_MIN, INBOX_MAX);
    const senders = sample(rng, namesOf(split), count);
    const topics = sample(rng, TOPICS, count);
    let minutesOfDay = randInt(rng, 14 * 60, 17 * 60);
    return senders.map((sender, i) => {
      const email = makeEmail(i, sender, topics[i], pick(rng, GREETINGS), pick(rng, SIGNOFFS), minutesOfDay);
      minutesOfDay -= randInt(rng, 4, 95);
      return email;
    });
  }

  function defaultInbox() {
    const times = [10 * 60 + 42, 10 * 60 + 5, 9 * 60 + 31, 8 * 60 + 50, 8 * 60 + 2];
    return DEFAULT_SENDERS.map((sender, i) =>
      makeEmail(i, sender, TOPICS[i], GREETINGS[i % GREETINGS.length], SIGNOFFS[i % SIGNOFFS.length], times[i]),
    );
  }

  function inboxFor(seed, split) {
    return seed === null ? defaultInbox() : generateInbox(seed, split);
  }

  // ---------- goals ----------

  function fillTemplate(template, fields) {
    return template.replace(/\{(\w+)\}/g, (_, key) => fields[key]);
  }

  // A goal whose names exist in the inbox of (seed, split); forward recipients are same-split names not in it.
  // The task is always drawn (then maybe overridden) so the rest of the draw does not depend on `task`.
  function checkedSeed(seed) {
    if (seed !== null && !Number.isSafeInteger(seed)) {
      throw new Error(`webmail: seed must be an integer or null, got ${seed}`);
    }
    return seed;
  }

  function checkedSplit(split) {
    if (split !== "train" && split !== "test") {
      throw new Error(`webmail: split must be 'train' or 'test', got '${split}'`);
    }
    return split;
  }

  function makeGoal(seed, split, task) {
    checkedSeed(seed);
    checkedSplit(split);
    if (task !== undefined && !TASKS.includes(task)) {
      throw new Error(`webmail: unknown task '${task}' (expected one of ${TASKS.join(", ")})`);
    }
    const emails = inboxFor(seed, split);
    const rng = mulberry32(((seed ?? 0) ^ GOAL_SALT) >>> 0);
    const drawnTask = pick(rng, TASKS);
    const chosenTask = task ?? drawnTask;
    const fields = { task: chosenTask, by: pick(rng, emails).sender };
    if (chosenTask === "forward") {
      const senders = new Set(emails.map((e) => e.sender));
      fields.to = pick(rng, namesOf(split).filter((name) => !senders.has(name)));
    } else if (chosenTask === "reply") {
      fields.message = pick(rng, REPLY_MESSAGES);
    }
    return { utterance: fillTemplate(pick(rng, GOAL_TEMPLATES[chosenTask]), fields), fields };
  }

  // ---------- state ----------

  const params = readParams(window.location.search);
  const state = {
    emails: params.error ? [] : inboxFor(params.seed, params.split),
    sent: [],
    deleted: [],
    view: "inbox", // "inbox" | "email" | "compose"
    openId: null,
    composeKind: null, // "reply" | "forward"
  };

  function openEmail() {
    return state.emails.find((e) => e.id === state.openId) ?? null;
  }

  // ---------- rendering ----------

  const root = document.getElementById("app");

  // el("button", {id: "send", type: "submit"}, "Send"): attributes set as properties where they exist.
  function el(tag, attrs = {}, ...children) {
    const node = document.createElement(tag);
    for (const [key, value] of Object.entries(attrs)) {
      if (key === "class") node.className = value;
      else if (key === "onclick") node.addEventListener("click", value);
      else if (key in node && !key.startsWith("data")) node[key] = value;
      else node.setAttribute(key, value);
    }
    for (const child of children) {
      if (child !== null && child !== false) node.append(child);
    }
    return node;
  }

  function topbar(title, leftButton, extra) {
    return el("header", { class: "topbar" }, leftButton, el("h1", { class: "title" }, title), extra ?? null);
  }

  function snippetOf(email) {
    const text = email.body.split("\n\n")[1];
    return text.length <= SNIPPET_CHARS ? text : `${text.slice(0, SNIPPET_CHARS).trimEnd()}…`;
  }

  function renderInbox(notice) {
    const count = state.emails.length;
    const header = topbar("Inbox", null, el("span", { class: "count" }, `${count} message${count === 1 ? "" : "s"}`));
    if (params.error) return [header, el("p", { class: "error", role: "alert" }, params.error)];
    const status = notice ? el("p", { class: "notice", role: "status" }, notice) : null;
    if (count === 0) return [header, status, el("p", { class: "empty" }, "Your inbox is empty")];
    const rows = state.emails.map((email) =>
      el(
        "li",
        {
          class: email.starred ? "email-row starred" : "email-row",
          tabIndex: 0,
          "data-sender": email.sender,
          onclick: () => show("email", email.id),
        },
        el("span", { class: "sender" }, email.sender),
        el("span", { class: "time" }, email.time),
        el("span", { class: "subject" }, email.subject),
        el("span", { class: "snippet" }, snippetOf(email)),
        email.starred ? el("span", { class: "star-mark", title: "Starred" }, "★") : null,
      ),
    );
    return [header, status, el("ul", { class: "email-list" }, ...rows)];
  }

  function renderEmail(email) {
    const back = el("button", { id: "back", type: "button", onclick: () => show("inbox") }, "Back");
    const actions = el(
      "div",
      { class: "actions" },
      el("button", { id: "reply", type: "button", onclick: () => compose("reply") }, "Reply"),
      el("button", { id: "forward", type: "button", onclick: () => compose("forward") }, "Forward"),
      el("button", { id: "star", type: "button", onclick: toggleStar }, email.starred ? "Unstar" : "Star"),
      el("button", { id: "delete", type: "button", class: "danger", onclick: deleteOpen }, "Delete"),
    );
    return [
      topbar("Message", back),
      el(
        "article",
        { class: "email-view" },
        el("h2", { class: "subject" }, email.subject),
        el(
          "div",
          { class: "meta" },
          el("span", { class: "sender" }, email.sender),
          el("span", { class: "recipient" }, "to me"),
          email.starred ? el("span", { class: "star-mark", title: "Starred" }, "★") : null,
          el("span", { class: "time" }, email.time),
        ),
        actions,
        el("div", { class: "body" }, email.body),
      ),
    ];
  }

  function renderCompose(email, kind, error) {
    const cancel = el("button", { id: "cancel", type: "button", onclick: () => show("email", email.id) }, "Cancel");
    const isReply = kind === "reply";
    const quoted = `\n\n---------- Forwarded message ----------\nFrom: ${email.sender}\nSubject: ${email.subject}\n\n${email.body}`;
    const form = el(
      "form",
      { id: "compose", class: "compose", autocomplete: "off", noValidate: true },
      el("label", { for: "to" }, "To"),
      el("input", { id: "to", type: "text", placeholder: "To", value: isReply ? email.sender : "" }),
      el("label", { for: "subject" }, "Subject"),
      el("input", { id: "subject", type: "text", value: `${isReply ? "Re" : "Fwd"}: ${email.subject}` }),
      el("label", { for: "message" }, "Message"),
      el("textarea", { id: "message", placeholder: "Message", value: isReply ? "" : quoted }),
      error ? el("p", { class: "error", role: "alert" }, error) : null,
      el("button", { id: "send", type: "submit", class: "primary" }, "Send"),
    );
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      send(email, kind, form);
    });
    return [topbar(isReply ? "Reply" : "Forward", cancel), form];
  }

  // Re-render the whole view. `message` is a one-off line: the inbox's status notice or the compose error.
  function show(view, openId = state.openId, message = null) {
    state.view = view;
    state.openId = openId;
    const email = openEmail();
    let children;
    if (view === "email" && email) children = renderEmail(email);
    else if (view === "compose" && email) children = renderCompose(email, state.composeKind, message);
    else {
      state.view = "inbox";
      children = renderInbox(message);
    }
    root.replaceChildren(...children.filter((child) => child !== null));
  }

  // ---------- actions ----------

  function compose(kind) {
    state.composeKind = kind;
    show("compose");
  }

  function send(email, kind, form) {
    const to = form.querySelector("#to").value.trim();
    if (!to) {
      // Keep what was typed: re-render only adds the error line, so copy the fields over.
      const subject = form.querySelector("#subject").value;
      const body = form.querySelector("#message").value;
      show("compose", email.id, "Add a recipient in the To field");
      root.querySelector("#subject").value = subject;
      root.querySelector("#message").value = body;
      return;
    }
    state.sent.push({
      kind,
      to,
      from_original: email.sender,
      subject: form.querySelector("#subject").value,
      body: form.querySelector("#message").value,
    });
    show("inbox", null, `Message sent to ${to}`);
  }

  function toggleStar() {
    const email = openEmail();
    email.starred = !email.starred;
    show("email");
  }

  function deleteOpen() {
    const email = openEmail();
    state.emails = state.emails.filter((e) => e.id !== email.id);
    state.deleted.push(email.sender);
    show("inbox", null, `Message from ${email.sender} deleted`);
  }

  // ---------- success checks ----------

  function same(a, b) {
    return String(a).trim().toLowerCase() === String(b).trim().toLowerCase();
  }

  // Reply text is compared ignoring case and runs of whitespace (an agent may type lower-cased goal tokens).
  function sameText(a, b) {
    const norm = (s) => String(s).trim().replace(/\s+/g, " ").toLowerCase();
    return norm(a) === norm(b);
  }

  function requireFields(goal, names) {
    for (const name of names) {
      if (typeof goal[name] !== "string" || goal[name].trim() === "") {
        throw new Error(`webmail.check: goal for task '${goal.task}' needs a non-empty '${name}' field`);
      }
    }
  }

  // True only when the goal's action happened and nothing else did (any extra send, delete or star fails).
  function check(goal) {
    const fields = goal && typeof goal.fields === "object" ? goal.fields : goal; // {fields, utterance} or bare
    if (!fields || !TASKS.includes(fields.task)) {
      throw new Error(`webmail.check: unknown task '${fields && fields.task}' (expected one of ${TASKS.join(", ")})`);
    }
    const starred = state.emails.filter((e) => e.starred).map((e) => e.sender);
    const sent = state.sent;
    switch (fields.task) {
      case "forward":
        requireFields(fields, ["by", "to"]);
        return (
          sent.length === 1 && sent[0].kind === "forward" && same(sent[0].from_original, fields.by) &&
          same(sent[0].to, fields.to) && state.deleted.length === 0 && starred.length === 0
        );
      case "reply":
        requireFields(fields, ["by", "message"]);
        return (
          sent.length === 1 && sent[0].kind === "reply" && same(sent[0].from_original, fields.by) &&
          same(sent[0].to, fields.by) && sameText(sent[0].body, fields.message) &&
          state.deleted.length === 0 && starred.length === 0
        );
      case "delete":
        requireFields(fields, ["by"]);
        return sent.length === 0 && state.deleted.length === 1 && same(state.deleted[0], fields.by) &&
          starred.length === 0;
      case "star":
        requireFields(fields, ["by"]);
        return sent.length === 0 && state.deleted.length === 0 && starred.length === 1 && same(starred[0], fields.by);
    }
    return false;
  }


  // ---------- reading a goal back from its words, and saying what happened ----------

  // parseGoal("Forward Bob's message to Alice") -> {task: "forward", by: "Bob", to: "Alice"}, by matching the
  // phrasings in data.js (case-insensitive); null when no phrasing fits.
  function parseGoal(utterance) {
    const text = String(utterance || "").trim();
    for (const task of TASKS) {
      for (const template of GOAL_TEMPLATES[task]) {
        const keys = [];
        const pattern = template
          .replace(/[.*+?^$()|[\]\\]/g, "\\$&")
          .replace(/\{(by|to|message)\}/g, (_, key) => {
            keys.push(key);
            return key === "message" ? "(.+?)" : "([A-Za-z][A-Za-z'-]*?)";
          });
        const match = new RegExp(`^${pattern}\\.?$`, "i").exec(text);
        if (match) {
          const fields = { task };
          keys.forEach((key, i) => { fields[key] = match[i + 1]; });
          return fields;
        }
      }
    }
    return null;
  }

  // describe() -> "forwarded Bob's message to Alice; starred Eve's message" (or "nothing done").
  function describe() {
    const parts = state.sent.map((m) => m.kind === "forward"
      ? `forwarded ${m.from_original}'s message to ${m.to}`
      : `replied to ${m.from_original} with "${m.body}"`);
    for (const name of state.deleted) parts.push(`deleted ${name}'s message`);
    for (const e of state.emails.filter((x) => x.starred)) parts.push(`starred ${e.sender}'s message`);
    return parts.length ? parts.join("; ") : "nothing done";
  }

  // ---------- public API (copies only, so callers cannot change the page's state by accident) ----------

  const copy = (value) => JSON.parse(JSON.stringify(value));

  window.webmail = Object.freeze({
    seed: params.seed,
    split: params.split,
    error: params.error,
    names: (split = params.split) => namesOf(split).slice(),
    get view() {
      return state.view;
    },
    get sent() {
      return copy(state.sent);
    },
    get deleted() {
      return copy(state.deleted);
    },
    get starred() {
      return state.emails.filter((e) => e.starred).map((e) => e.sender);
    },
    inbox: () => copy(state.emails),
    // generate(seed, split): the inbox that ?seed=seed&split=split shows (null seed: the default inbox).
    generate: (seed, split = "train") => copy(inboxFor(checkedSeed(seed), checkedSplit(split))),
    check,
    parseGoal,
    describe,
    // randomGoal(seed, split): {utterance, fields}; defaults to this page's seed and split.
    randomGoal: (seed = params.seed, split = params.split) => makeGoal(seed, split, undefined),
    // goal(task, seed, split): like randomGoal but for a chosen task.
    goal: (task, seed = params.seed, split = params.split) => makeGoal(seed, split, task),
  });

  show("inbox", null);
})();
