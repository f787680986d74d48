// The class report's page (blender_phong/report_page, copied into every report folder).
// Data come from data.js (window.PHONG_REPORT), traces-handout.js (PHONG_TRACES_SHARED, the
// handout's part of the traces at the grid) and students/SLUG/traces.js (PHONG_TRACES[slug]),
// all loaded by <script src>, so the page works from file://. The page computes nothing of
// the formula: every trace value shown is one explain_pixel wrote.
"use strict";

(function () {
  const R = window.PHONG_REPORT;
  const SHARED = window.PHONG_TRACES_SHARED || [];
  window.PHONG_TRACES = window.PHONG_TRACES || {};
  const $ = (sel) => document.querySelector(sel);
  const el = (tag, attrs, ...kids) => {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === "class") e.className = v;
      else if (k === "text") e.textContent = v;
      else e.setAttribute(k, v);
    }
    for (const kid of kids) if (kid != null) e.append(kid);
    return e;
  };
  const num = (x, digits) => {
    if (x == null) return "–";
    if (Number.isInteger(x)) return String(x);
    const a = Math.abs(x);
    return a < 1e-3 || a >= 1e6 ? x.toExponential((digits || 4) - 1) : x.toPrecision(digits || 4);
  };
  const pct = (x) => (x == null ? "–" : (100 * x).toFixed(x >= 0.9995 && x < 1 ? 3 : 2) + " %");

  const state = { student: null, mode: "side", zoom: 1, pixel: null, flickerTimer: null,
                  flickerShow: 0, paused: false };

  // ---------------------------------------------------------------- the table
  function header() {
    $("#title").textContent = R.title;
    const c = R.counts;
    $("#meta").textContent = `${R.students.length} submissions: ${c.PASS} pass, ${c.FAIL} fail` +
      (c.INVALID ? `, ${c.INVALID} invalid` : "") +
      ` · ${R.width}×${R.height} · graded ${R.generated} in ${R.seconds} s`;
    const notes = [];
    notes.push(R.flip.available
      ? `FLIP: mean LDR-FLIP of the sRGB pictures at ${R.flip.ppd} pixels per degree — what a ` +
        "person sees when the two alternate; the verdict is the exact check, never FLIP."
      : R.flip.note);
    notes.push(`Traces: the handout's part at a grid every ${R.grid.step} px (shared by the ` +
      `class), and the full trace at up to ${R.failing_traces} failing pixels per submission.`);
    if (R.ignored.length) notes.push(`Ignored (not submissions): ${R.ignored.join(", ")}.`);
    $("#notes").textContent = notes.join(" ");
  }

  function table() {
    const body = $("#grades tbody");
    for (const s of R.students) {
      const thumb = (src, alt) => (src ? el("img", { src, alt, class: "thumb" }) : null);
      const tr = el("tr", { "data-slug": s.slug, class: "row " + s.verdict.toLowerCase() },
        el("td", { text: s.student }),
        el("td", {}, el("span", { class: "verdict " + s.verdict.toLowerCase(),
                                  text: s.verdict })),
        el("td", { class: "diagnosis", title: s.diagnosis_line || "",
                   text: !s.diagnosis ? "" : s.diagnosis_matches || s.diagnosis === "none"
                     ? s.diagnosis_title : "closest: " + s.diagnosis_title }),
        el("td", { class: "n", text: s.max_abs == null ? "–" : num(s.max_abs, 3),
                   title: s.space ? `judged in ${s.space} to ${num(s.tolerance, 3)}` : "" }),
        el("td", { class: "n", text: pct(s.within_share) }),
        el("td", { class: "n", text: s.flip == null ? "–" : num(s.flip, 3) }),
        el("td", {}, thumb(s.image, `${s.student}'s image`)),
        el("td", {}, thumb(s.heat, `${s.student}'s heat-map`)),
        el("td", { class: "summary", text: s.summary }));
      tr.addEventListener("click", () => {
        select(s.slug);
        $("#viewer").scrollIntoView({ block: "start" });
      });
      body.append(tr);
    }
  }

  // ---------------------------------------------------------------- the viewer
  function student(slug) { return R.students.find((s) => s.slug === slug); }

  function select(slug) {
    const s = student(slug);
    if (!s) return;
    state.student = s;
    state.pixel = null;
    document.querySelectorAll("#grades tr.row").forEach((tr) =>
      tr.classList.toggle("selected", tr.dataset.slug === slug));
    $("#viewer").hidden = false;
    $("#student-name").textContent = s.student;
    $("#student-summary").textContent = s.summary +
      (s.diagnosis_line ? "  —  " + s.diagnosis_line : "");
    $("#trace").hidden = true;
    if (location.hash !== "#" + slug) history.replaceState(null, "", "#" + slug);
    if (!s.image) { $("#stage").replaceChildren(el("p", { text: "nothing to show: " +
                                                         s.summary })); return; }
    draw();
    if (!window.PHONG_TRACES[slug] && s.traces) {
      const script = el("script", { src: s.traces });
      script.addEventListener("load", () => { if (state.pixel) showTrace(...state.pixel); });
      document.head.append(script);
    }
  }

  function sources() {
    const s = state.student;
    return { reference: R.reference, image: s.image, heat: s.heat };
  }

  function frame(names, cls) {
    const z = state.zoom;
    const f = el("div", { class: "frame " + (cls || ""),
                          style: `width:${R.width * z}px;height:${R.height * z}px` });
    const src = sources();
    for (const name of names) {
      f.append(el("img", { src: src[name], alt: name, "data-layer": name, draggable: "false",
                           width: R.width * z, height: R.height * z }));
    }
    f.append(el("div", { class: "marker", hidden: "" }));
    f.addEventListener("click", (e) => {
      const r = f.getBoundingClientRect();
      const x = Math.floor((e.clientX - r.left) / state.zoom);
      const y = Math.floor((e.clientY - r.top) / state.zoom);
      if (x >= 0 && y >= 0 && x < R.width && y < R.height) showTrace(x, y);
    });
    return f;
  }

  function draw() {
    clearInterval(state.flickerTimer);
    const stage = $("#stage");
    stage.replaceChildren();
    $("#swipe-control").hidden = state.mode !== "swipe";
    $("#flicker-control").hidden = state.mode !== "flicker";
    if (state.mode === "side") {
      for (const [name, label] of [["reference", "reference"], ["image", "submission"],
                                   ["heat", "heat-map"]]) {
        stage.append(el("figure", {}, frame([name]), el("figcaption", { text: label })));
      }
    } else if (state.mode === "flicker") {
      const pair = $("#flicker-pair").value.split(",");
      const f = frame(pair, "stack");
      stage.append(el("figure", {}, f, el("figcaption", { id: "flicker-caption" })));
      state.flickerShow = 0;
      flick(f, pair);
      state.flickerTimer = setInterval(() => { if (!state.paused) flick(f, pair); }, 700);
    } else {
      const f = frame(["reference", "image"], "stack swipe");
      f.append(el("div", { class: "divider" }));
      stage.append(el("figure", {}, f,
        el("figcaption", { text: "left of the line: the submission; right: the reference" })));
      swipe();
    }
    if (state.pixel) mark(...state.pixel);
  }

  function flick(f, pair) {
    const imgs = f.querySelectorAll("img");
    imgs[1].style.visibility = state.flickerShow ? "visible" : "hidden";
    const label = pair[state.flickerShow];
    $("#flicker-showing").textContent = "showing: " + label;
    const cap = $("#flicker-caption");
    if (cap) cap.textContent = "showing: " + label;
    state.flickerShow = 1 - state.flickerShow;
  }

  function swipe() {
    const v = Number($("#swipe").value);
    const top = document.querySelector(".frame.swipe img[data-layer=image]");
    const line = document.querySelector(".frame.swipe .divider");
    if (!top) return;
    top.style.clipPath = `inset(0 ${100 - v}% 0 0)`;
    line.style.left = `${v}%`;
  }

  function mark(x, y) {
    const z = state.zoom;
    document.querySelectorAll(".frame .marker").forEach((m) => {
      m.hidden = false;
      const pad = z < 4 ? 3 : 0;
      Object.assign(m.style, { left: `${x * z - pad}px`, top: `${y * z - pad}px`,
                               width: `${z + 2 * pad}px`, height: `${z + 2 * pad}px` });
    });
  }

  // ---------------------------------------------------------------- traces
  function traced() {
    // every pixel with a trace for this student: [x, y, kind, where]
    const out = R.grid.points.map(([x, y], i) => [x, y, "grid", i]);
    for (const [x, y] of state.student.traced) out.push([x, y, "failing", `${x},${y}`]);
    return out;
  }

  function nearest(x, y) {
    let best = null, bestD = Infinity;
    for (const t of traced()) {
      const d = (t[0] - x) ** 2 + (t[1] - y) ** 2;
      if (d < bestD || (d === bestD && t[2] === "failing")) { best = t; bestD = d; }
    }
    return best;
  }

  function traceAt(t) {
    const mine = window.PHONG_TRACES[state.student.slug];
    if (!mine) return null;
    if (t[2] === "grid") return { trace: SHARED[t[3]], submission: mine.grid[t[3]] };
    const p = mine.pixels[t[3]];
    const gi = R.grid.points.findIndex(([x, y]) => x === t[0] && y === t[1]);
    const shared = p.shared && gi >= 0 ? SHARED[gi] : {};
    return { trace: Object.assign({}, shared, p.trace), submission: p.submission };
  }

  function showTrace(cx, cy) {
    state.pixel = [cx, cy];
    const box = $("#trace");
    box.hidden = false;
    const t = nearest(cx, cy);
    if (!t) { box.replaceChildren(el("p", { text: "no traced pixel" })); return; }
    mark(t[0], t[1]);
    const data = traceAt(t);
    const title = el("h3", { id: "trace-title", "data-x": t[0], "data-y": t[1],
                             text: `pixel x=${t[0]} y=${t[1]}` +
                                   (t[2] === "failing" ? " (a failing pixel)" : "") });
    const kids = [title];
    if (t[0] !== cx || t[1] !== cy) {
      kids.push(el("p", { class: "note", text:
        `You clicked x=${cx} y=${cy}; the nearest traced pixel is shown. For that pixel: ` +
        `blender-phong explain ${R.handout} --pixel ${cx} ${cy} ${state.student.file}` }));
    }
    if (!data) {
      kids.push(el("p", { text: "loading the traces…" }));
    } else {
      kids.push(el("h4", { text: "this submission" }), tree(data.submission, "submission"));
      kids.push(el("h4", { text: "the trace (explain_pixel)" }), tree(data.trace, "trace"));
    }
    box.replaceChildren(...kids);
  }

  function isVector(v) { return Array.isArray(v) && v.every((x) => typeof x === "number"); }

  function tree(value, path) {
    // a JSON value as nested tables; every leaf carries its path and its exact value
    if (value !== null && typeof value === "object" && !isVector(value)) {
      const t = el("table", { class: "tree" });
      const entries = Array.isArray(value) ? value.map((v, i) => [i, v]) : Object.entries(value);
      for (const [k, v] of entries) {
        t.append(el("tr", {}, el("th", { text: String(k) }), el("td", {}, tree(v, `${path}.${k}`))));
      }
      return t;
    }
    const text = isVector(value) ? "(" + value.map((x) => num(x, 6)).join(", ") + ")"
      : typeof value === "number" ? num(value, 6) : String(value);
    return el("span", { class: "leaf", "data-key": path, "data-value": JSON.stringify(value),
                        text });
  }

  // ---------------------------------------------------------------- controls
  function controls() {
    document.querySelectorAll("[data-mode]").forEach((b) => b.addEventListener("click", () => {
      state.mode = b.dataset.mode;
      document.querySelectorAll("[data-mode]").forEach((o) => o.classList.toggle("on", o === b));
      if (state.student && state.student.image) draw();
    }));
    const zoom = $("#zoom");
    state.zoom = Math.max(1, Math.min(16, 2 ** Math.floor(Math.log2(Math.max(1, 400 / R.width)))));
    zoom.value = String(state.zoom);
    zoom.addEventListener("change", () => { state.zoom = Number(zoom.value); draw(); });
    $("#swipe").addEventListener("input", swipe);
    $("#flicker-pair").addEventListener("change", draw);
    $("#flicker-pause").addEventListener("click", () => {
      state.paused = !state.paused;
      $("#flicker-pause").textContent = state.paused ? "play" : "pause";
    });
  }

  header();
  table();
  controls();
  const first = decodeURIComponent(location.hash.slice(1));
  select(student(first) ? first : (R.students.find((s) => s.image) || {}).slug);
})();
