// #/replay/<id>?generation=&individual= : one individual's evaluation re-run on the server and
// animated on a canvas: trails coloured by the active behaviour, IR fields shaded by their
// readings, moving obstacles, battery, collision (x) and depletion (square) marks; play, pause
// and scrub; a timeline of behaviours, utilities and battery under it.

import { api } from "./api.js";
import { behaviourLegend, colourOf, nameOf, outcome } from "./behaviours.js";
import { errorBox, h, num, pct, replace, s } from "./dom.js";

const ARENA_PX = 640;
const TIMELINE_PX = 960;
const WALL = "#222222";
const OBSTACLE = "#c8c8c8";
const MOVER = "#ff7f0e";
const MOVER_TRAIL = "rgba(154,154,154,0.55)";
const SPEEDS = [0.25, 0.5, 1, 2, 5, 10, 25];

export function mount(root, id, query) {
  const generation = query.get("generation");
  const individual = query.get("individual");
  const path = `/experiments/${encodeURIComponent(id)}`;
  const params = new URLSearchParams();
  if (generation !== null && generation !== "") params.set("generation", generation);
  if (individual !== null && individual !== "" && params.has("generation")) params.set("individual", individual);

  const genInput = h("input", { type: "number", min: 0, id: "replay-generation", value: generation ?? "", placeholder: "best" });
  const indInput = h("input", { type: "number", min: 0, id: "replay-individual", value: individual ?? "", placeholder: "fittest" });
  const load = (event) => {
    event.preventDefault();
    const next = new URLSearchParams();
    if (genInput.value !== "") next.set("generation", genInput.value);
    if (indInput.value !== "" && genInput.value !== "") next.set("individual", indInput.value);
    window.location.hash = `#/replay/${encodeURIComponent(id)}${next.size ? `?${next}` : ""}`;
  };
  const body = h("div", { id: "replay" }, h("p", { class: "muted" },
    "Re-running the evaluation on the server…"));
  replace(root,
    h("p", { class: "crumbs" }, h("a", { href: "#/" }, "Experiments"), " / ",
      h("a", { href: `#/experiments/${encodeURIComponent(id)}` }, id), " / replay"),
    h("div", { class: "page-head" }, h("h1", {}, "Replay"), h("span", { class: "spacer" }),
      h("form", { class: "inline", onsubmit: load },
        h("label", {}, "generation ", genInput), h("label", {}, "individual ", indInput),
        h("button", { type: "submit" }, "Load"))),
    body);

  const controller = new AbortController();
  let player = null;
  const suffix = params.size ? `?${params}` : "";
  Promise.all([
    api(`${path}/arena`, { signal: controller.signal }),
    api(`${path}/replay${suffix}`, { signal: controller.signal }),
  ]).then(([arena, trace]) => {
    player = new Player(body, arena, trace, path);
  }).catch((error) => {
    if (error.name !== "AbortError") replace(body, errorBox(error, { title: "Could not replay" }));
  });
  return () => {
    controller.abort();
    if (player) player.destroy();
  };
}

/** Index of the last valid pose sample of a copy (poses are zero after termination). */
function lastSample(copy, stride, frames) {
  return copy.termination_step < 0 ? frames - 1 : Math.min(frames - 1, Math.floor(copy.termination_step / stride));
}

class Player {
  constructor(container, arena, trace, path) {
    this.arena = arena;
    this.trace = trace;
    this.frames = trace.copies[0].poses.length;
    this.samples = this.frames - 1;
    this.last = trace.copies.map((c) => lastSample(c, trace.stride, this.frames));
    this.frame = 0;
    this.copy = 0;
    this.speed = 1;
    this.playing = false;
    this.raf = null;
    this.dpr = Math.min(2, window.devicePixelRatio || 1);
    this.build(container, path);
    this.staticLayer = this.drawStatic();
    this.timelineLayer = null;
    this.renderTimeline();
    this.show(0);
    this.onKey = (event) => {
      // keys typed into a control (or a focused button's own space) are not shortcuts
      if (event.target.closest?.("input, textarea, select, button, a")) return;
      if (event.key === " ") { event.preventDefault(); this.toggle(); }
      else if (event.key === "ArrowRight") this.seek(this.frame + 1);
      else if (event.key === "ArrowLeft") this.seek(this.frame - 1);
    };
    document.addEventListener("keydown", this.onKey);
  }

  destroy() {
    this.pause();
    document.removeEventListener("keydown", this.onKey);
  }

  build(container, path) {
    const t = this.trace;
    const reproduced = t.reproduces_stored_fitness;
    const W = ARENA_PX;
    const Hpx = Math.round(W * (this.arena.height_m / this.arena.width_m));
    this.canvas = h("canvas", { id: "arena-canvas", width: W * this.dpr, height: Hpx * this.dpr, class: "arena" });
    this.canvas.style.aspectRatio = `${W} / ${Hpx}`;
    this.playButton = h("button", { type: "button", id: "play", class: "primary", onclick: () => this.toggle() }, "Play");
    this.scrub = h("input", {
      type: "range", id: "scrub", min: 0, max: this.frames - 1, step: 1, value: 0, "aria-label": "frame",
      oninput: (e) => { this.pause(); this.show(Number(e.target.value)); },
    });
    this.counter = h("span", { id: "frame-counter", class: "counter" });
    const speed = h("select", { id: "speed", "aria-label": "speed", onchange: (e) => { this.speed = Number(e.target.value); } },
      SPEEDS.map((v) => h("option", { value: v, selected: v === 1 }, `${v}×`)));
    this.copyRows = t.copies.map((c, k) => h("tr", {
      class: "clickable", "data-copy": k, onclick: () => this.choose(k),
    }, h("td", {}, `copy ${k}`), h("td", { class: "num" }, num(c.fitness)),
    h("td", {}, outcome(c.termination)),
    h("td", { class: "num" }, c.termination_step < 0 ? "–" : String(c.termination_step))));
    this.side = {
      active: h("div", { class: "active-behaviour", id: "active-behaviour" }),
      battery: h("div", { class: "gauge", id: "battery", role: "meter", "aria-label": "battery" },
        h("div", { class: "gauge-fill" }), h("span", { class: "gauge-text" })),
      sensors: h("div", { id: "sensors" }),
      utilities: h("div", { id: "utility-values" }),
      abstract: h("div", { id: "abstract-values", class: "small" }),
    };
    this.timeline = h("canvas", { id: "timeline", width: TIMELINE_PX * this.dpr, height: 10, class: "timeline" });
    const seekFrom = (event) => {
      const box = this.timeline.getBoundingClientRect();
      const x = ((event.clientX - box.left) / box.width) * TIMELINE_PX;
      const f = Math.round(((x - this.tl.left) / this.tl.width) * this.samples);
      this.pause();
      this.show(Math.max(0, Math.min(this.frames - 1, f)));
    };
    let dragging = false;
    this.timeline.addEventListener("pointerdown", (e) => { dragging = true; this.timeline.setPointerCapture(e.pointerId); seekFrom(e); });
    this.timeline.addEventListener("pointermove", (e) => { if (dragging) seekFrom(e); });
    this.timeline.addEventListener("pointerup", () => { dragging = false; });

    replace(container,
      h("p", { class: "replay-info" },
        h("strong", {}, `generation ${t.generation}, individual ${t.individual}`),
        `: fitness ${num(t.fitness)} m over ${t.copies.length} copies of ${t.steps} steps (${(t.steps * t.dt_s).toFixed(1)} s); `,
        reproduced === true ? h("span", { class: "ok" }, "reproduces the stored fitness")
          : reproduced === false ? h("span", { class: "bad" }, `does NOT reproduce the stored fitness ${num(t.stored_fitness)}`)
            : h("span", { class: "muted" }, "not evaluated yet"),
        t.stride > 1 ? h("span", { class: "muted" }, ` · every ${t.stride}th step shown`) : null,
        " · ", h("a", { href: `${path}/replay/arena.png?generation=${t.generation}&individual=${t.individual}`, target: "_blank", rel: "noopener" }, "trails PNG")),
      h("div", { class: "replay-grid" },
        h("div", { class: "stage" }, this.canvas,
          h("div", { class: "controls" }, this.playButton, this.scrub, speed), this.counter),
        h("div", { class: "side" },
          h("table", { class: "data compact copies" }, h("thead", {}, h("tr", {},
            ["copy", "fitness (m)", "outcome", "ended at"].map((x) => h("th", {}, x)))), h("tbody", {}, this.copyRows)),
          h("h3", {}, "Active behaviour"), this.side.active,
          h("h3", {}, "Battery"), this.side.battery,
          h("h3", {}, "IR sensors"), this.side.sensors,
          h("h3", {}, "Utilities"), this.side.utilities,
          this.side.abstract)),
      h("section", { class: "panel" }, h("h2", {}, "Timeline"),
        h("p", { class: "muted small" }, "Behaviour of every copy; utilities and battery of the chosen copy. Click or drag to seek."),
        this.timeline),
      h("div", { class: "legend-row" }, behaviourLegend(t.behaviours),
        h("ul", { class: "legend-list" },
          h("li", {}, h("span", { class: "swatch mover" }), "moving obstacle"),
          h("li", {}, "× collision"), h("li", {}, "■ battery depleted"),
          h("li", {}, h("span", { class: "swatch ir" }), "IR field, darker = stronger reading"))));
  }

  // -- geometry -------------------------------------------------------------------------------

  get k() {
    const margin = 8;
    const W = ARENA_PX;
    const Hpx = W * (this.arena.height_m / this.arena.width_m);
    return Math.min((W - 2 * margin) / this.arena.width_m, (Hpx - 2 * margin) / this.arena.height_m);
  }

  px(x, y) {
    const margin = 8;
    const k = this.k;
    return [margin + x * k, margin + (this.arena.height_m - y) * k];
  }

  drawStatic() {
    const layer = document.createElement("canvas");
    layer.width = this.canvas.width;
    layer.height = this.canvas.height;
    const ctx = layer.getContext("2d");
    ctx.scale(this.dpr, this.dpr);
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, layer.width, layer.height);
    ctx.lineJoin = "round";
    for (const o of this.arena.obstacles) {
      ctx.beginPath();
      if (o.polygon) {
        o.polygon.forEach(([x, y], i) => (i ? ctx.lineTo(...this.px(x, y)) : ctx.moveTo(...this.px(x, y))));
        ctx.closePath();
      } else if (o.circle) {
        const [cx, cy] = this.px(...o.circle.center);
        ctx.arc(cx, cy, o.circle.radius * this.k, 0, 2 * Math.PI);
      }
      ctx.fillStyle = OBSTACLE;
      ctx.fill();
      ctx.strokeStyle = WALL;
      ctx.lineWidth = 1;
      ctx.stroke();
    }
    const [x0, y0] = this.px(0, this.arena.height_m);
    ctx.strokeStyle = WALL;
    ctx.lineWidth = 3;
    ctx.strokeRect(x0, y0, this.arena.width_m * this.k, this.arena.height_m * this.k);
    // start poses of the copies, as hollow circles
    ctx.lineWidth = 1;
    ctx.strokeStyle = "rgba(34,34,34,0.5)";
    for (const c of this.trace.copies) {
      const [x, y] = this.px(c.poses[0][0], c.poses[0][1]);
      ctx.beginPath();
      ctx.arc(x, y, this.arena.body_radius_m * this.k, 0, 2 * Math.PI);
      ctx.stroke();
    }
    return layer;
  }

  // -- playing --------------------------------------------------------------------------------

  toggle() {
    if (this.playing) this.pause();
    else this.play();
  }

  play() {
    if (this.frame >= this.frames - 1) this.show(0);
    this.playing = true;
    this.playButton.textContent = "Pause";
    let before = null;
    let carry = 0;
    const framesPerSecond = 1 / (this.trace.dt_s * this.trace.stride);
    const tick = (now) => {
      if (!this.playing) return;
      if (before !== null) {
        carry += ((now - before) / 1000) * framesPerSecond * this.speed;
        const step = Math.floor(carry);
        if (step > 0) {
          carry -= step;
          const next = Math.min(this.frames - 1, this.frame + step);
          this.show(next);
          if (next >= this.frames - 1) {
            this.pause();
            return;
          }
        }
      }
      before = now;
      this.raf = window.requestAnimationFrame(tick);
    };
    this.raf = window.requestAnimationFrame(tick);
  }

  pause() {
    this.playing = false;
    if (this.raf !== null) window.cancelAnimationFrame(this.raf);
    this.raf = null;
    if (this.playButton) this.playButton.textContent = this.frame >= this.frames - 1 ? "Replay" : "Play";
  }

  seek(frame) {
    this.pause();
    this.show(Math.max(0, Math.min(this.frames - 1, frame)));
  }

  choose(copy) {
    this.copy = copy;
    this.renderTimeline();
    this.show(this.frame);
  }

  show(frame) {
    this.frame = frame;
    this.scrub.value = String(frame);
    if (!this.playing) this.playButton.textContent = frame >= this.frames - 1 ? "Replay" : "Play";
    const t = this.trace;
    const step = frame * t.stride;
    this.counter.dataset.frame = String(frame);
    this.counter.textContent = `frame ${frame} / ${this.frames - 1} · step ${Math.min(step, t.steps)} / ${t.steps} · t = ${(Math.min(step, t.steps) * t.dt_s).toFixed(2)} s`;
    for (const [k, row] of this.copyRows.entries()) row.classList.toggle("chosen", k === this.copy);
    this.drawArena();
    this.drawSide();
    this.drawCursor();
  }

  // -- the arena at the current frame ---------------------------------------------------------

  drawArena() {
    const ctx = this.canvas.getContext("2d");
    const t = this.trace;
    const f = this.frame;
    const k = this.k;
    const r = this.arena.body_radius_m * k;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(this.staticLayer, 0, 0);
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    ctx.lineCap = "round";
    ctx.lineJoin = "round";

    // moving obstacles' trails
    const movers = t.moving_obstacles;
    const nMovers = movers.length ? movers[0].length : 0;
    ctx.strokeStyle = MOVER_TRAIL;
    ctx.lineWidth = 1;
    for (let j = 0; j < nMovers; j++) {
      ctx.beginPath();
      for (let i = 0; i <= f && i < movers.length; i++) {
        const [x, y] = this.px(movers[i][j][0], movers[i][j][1]);
        if (i) ctx.lineTo(x, y);
        else ctx.moveTo(x, y);
      }
      ctx.stroke();
    }

    // the copies' trails, one path per run of the same behaviour
    t.copies.forEach((c, ci) => {
      const end = Math.min(f, this.last[ci]);
      ctx.globalAlpha = ci === this.copy ? 1 : 0.55;
      ctx.lineWidth = ci === this.copy ? 2.2 : 1.5;
      let i = 0;
      while (i < end) {
        const a = c.active[i];
        let j = i;
        while (j < end && c.active[j] === a) j++;
        if (a >= 0) {
          ctx.strokeStyle = colourOf(t.behaviours[a]);
          ctx.beginPath();
          ctx.moveTo(...this.px(c.poses[i][0], c.poses[i][1]));
          for (let q = i + 1; q <= j; q++) ctx.lineTo(...this.px(c.poses[q][0], c.poses[q][1]));
          ctx.stroke();
        }
        i = j;
      }
    });
    ctx.globalAlpha = 1;

    // IR fields and bodies of the copies
    const half = this.arena.sensor_aperture_rad / 2;
    const edge = (this.arena.sensor_range_m / Math.cos(half)) * k;
    t.copies.forEach((c, ci) => {
      const at = Math.min(f, this.last[ci]);
      const [x, y, heading] = c.poses[at];
      const alive = at === f && !(c.termination_step >= 0 && f * t.stride >= c.termination_step);
      const [cx, cy] = this.px(x, y);
      if (alive) {
        const reading = c.sensors[Math.min(at, this.samples - 1)] || [];
        this.arena.sensor_poses.forEach(([sx, sy, sh], q) => {
          const wx = x + Math.cos(heading) * sx - Math.sin(heading) * sy;
          const wy = y + Math.sin(heading) * sx + Math.cos(heading) * sy;
          const [ax, ay] = this.px(wx, wy);
          const dir = -(heading + sh); // canvas y points down
          const v = Math.max(0, Math.min(1, reading[q] || 0));
          ctx.beginPath();
          ctx.moveTo(ax, ay);
          ctx.lineTo(ax + edge * Math.cos(dir - half), ay + edge * Math.sin(dir - half));
          ctx.lineTo(ax + edge * Math.cos(dir + half), ay + edge * Math.sin(dir + half));
          ctx.closePath();
          ctx.fillStyle = v > 0 ? `rgba(214,39,40,${0.15 + 0.7 * v})` : "rgba(31,119,180,0.08)";
          ctx.fill();
        });
      }
      const a = c.active[Math.min(at, this.samples - 1)];
      ctx.beginPath();
      ctx.arc(cx, cy, r, 0, 2 * Math.PI);
      ctx.fillStyle = alive ? "#ffffff" : "#dddddd";
      ctx.fill();
      ctx.lineWidth = ci === this.copy ? 3 : 2;
      ctx.strokeStyle = alive && a >= 0 ? colourOf(t.behaviours[a]) : "#666666";
      ctx.stroke();
      ctx.beginPath();
      ctx.moveTo(cx, cy);
      ctx.lineTo(cx + r * Math.cos(-heading), cy + r * Math.sin(-heading));
      ctx.strokeStyle = WALL;
      ctx.lineWidth = 1.5;
      ctx.stroke();
      ctx.fillStyle = WALL;
      ctx.font = "11px system-ui, sans-serif";
      ctx.fillText(String(ci), cx + r + 2, cy - r - 1);
      if (!alive) this.mark(ctx, cx, cy, c.termination);
    });

    // moving obstacles
    if (nMovers) {
      const row = movers[Math.min(f, movers.length - 1)];
      for (const [mx, my, mh] of row) {
        const [x, y] = this.px(mx, my);
        ctx.beginPath();
        ctx.arc(x, y, r, 0, 2 * Math.PI);
        ctx.fillStyle = MOVER;
        ctx.fill();
        ctx.strokeStyle = "#8a4100";
        ctx.lineWidth = 1;
        ctx.stroke();
        ctx.beginPath();
        ctx.moveTo(x, y);
        ctx.lineTo(x + r * Math.cos(-mh), y + r * Math.sin(-mh));
        ctx.strokeStyle = "#ffffff";
        ctx.lineWidth = 1.5;
        ctx.stroke();
      }
    }
  }

  mark(ctx, x, y, reason) {
    ctx.strokeStyle = "#000000";
    ctx.fillStyle = "#000000";
    ctx.lineWidth = 2.5;
    const d = 7;
    if (reason === "battery") {
      ctx.fillRect(x - d / 1.4, y - d / 1.4, (2 * d) / 1.4, (2 * d) / 1.4);
    } else if (reason.startsWith("collision")) {
      ctx.beginPath();
      ctx.moveTo(x - d, y - d);
      ctx.lineTo(x + d, y + d);
      ctx.moveTo(x + d, y - d);
      ctx.lineTo(x - d, y + d);
      ctx.stroke();
    }
  }

  // -- the chosen copy's state ----------------------------------------------------------------

  drawSide() {
    const t = this.trace;
    const c = t.copies[this.copy];
    const at = Math.min(this.frame, this.last[this.copy]);
    const sample = Math.min(at, this.samples - 1);
    const ended = c.termination_step >= 0 && this.frame * t.stride >= c.termination_step;
    const a = ended ? -1 : c.active[sample];
    replace(this.side.active, a >= 0
      ? [h("span", { class: "swatch", style: { background: colourOf(t.behaviours[a]) } }),
          h("code", {}, t.behaviours[a]), " ", nameOf(t.behaviours[a])]
      : h("span", { class: "bad" }, c.termination === "battery" ? "battery depleted"
        : c.termination === "collision_moving" ? "collided with a moving obstacle" : "collided"));
    const charge = ended && c.termination === "battery" ? 0 : c.battery[at];
    const fill = this.side.battery.firstChild;
    fill.style.width = `${Math.max(0, Math.min(1, charge)) * 100}%`;
    fill.className = `gauge-fill ${charge > 0.5 ? "high" : charge > 0.2 ? "mid" : "low"}`;
    this.side.battery.lastChild.textContent = pct(charge, 1);
    this.side.battery.dataset.value = String(charge);

    // IR readings as bars
    const reading = ended ? [] : c.sensors[sample] || [];
    const n = this.arena.sensor_poses.length;
    const bw = 22;
    const chart = s("svg", { viewBox: `0 0 ${n * bw} 64`, class: "bars" });
    for (let q = 0; q < n; q++) {
      const v = Math.max(0, Math.min(1, reading[q] || 0));
      chart.append(
        s("rect", { x: q * bw + 3, y: 4, width: bw - 6, height: 44, class: "bar-bg" }),
        s("rect", { x: q * bw + 3, y: 4 + 44 * (1 - v), width: bw - 6, height: 44 * v, class: "bar" },
          s("title", {}, `S${q} = ${v.toFixed(3)}`)),
        s("text", { x: q * bw + bw / 2, y: 60, "text-anchor": "middle", class: "tick" }, `S${q}`));
    }
    replace(this.side.sensors, chart);

    // utilities, the largest (the one that runs) first in bold
    const utilities = ended ? [] : c.utilities[sample] || [];
    const scale = Math.max(1e-9, ...utilities.map(Math.abs));
    replace(this.side.utilities, h("table", { class: "data compact utilities" }, h("tbody", {},
      t.behaviours.map((code, q) => {
        const v = utilities[q];
        const w = v === undefined ? 0 : (Math.abs(v) / scale) * 50;
        return h("tr", { class: q === a ? "running" : "" },
          h("td", {}, h("span", { class: "swatch", style: { background: colourOf(code) } }), code),
          h("td", { class: "num" }, v === undefined ? "–" : v.toFixed(3)),
          h("td", { class: "ubar" }, h("span", {
            class: "ubar-fill",
            style: { width: `${w}%`, marginLeft: v < 0 ? `${50 - w}%` : "50%", background: colourOf(code) },
          })));
      }))));
    const abstract = ended ? [] : c.abstract[sample] || [];
    // x[B] wears B's colour, as in the PNG timeline (core/render/timeline.py).
    replace(this.side.abstract, t.utility_behaviours.length
      ? ["abstract variables: ", t.utility_behaviours.map((code, q) => [
          q ? ", " : "",
          h("span", { class: "swatch", style: { background: colourOf(code) } }),
          `x[${code}] = ${abstract[q] === undefined ? "–" : abstract[q].toFixed(3)}`])]
      : null);
  }

  // -- the timeline ---------------------------------------------------------------------------

  renderTimeline() {
    const t = this.trace;
    const copies = t.copies.length;
    const band = 12;
    const left = 64;
    const width = TIMELINE_PX - left - 12;
    const bandsH = copies * (band + 3);
    const utilTop = 8 + bandsH + 14;
    const utilH = 120;
    const battTop = utilTop + utilH + 16;
    const battH = 50;
    const height = battTop + battH + 22;
    this.tl = { left, width, height };
    this.timeline.height = height * this.dpr;
    this.timeline.style.aspectRatio = `${TIMELINE_PX} / ${height}`;
    const layer = document.createElement("canvas");
    layer.width = this.timeline.width;
    layer.height = this.timeline.height;
    const ctx = layer.getContext("2d");
    ctx.scale(this.dpr, this.dpr);
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, TIMELINE_PX, height);
    ctx.font = "11px system-ui, sans-serif";
    const X = (i) => left + (i / Math.max(1, this.samples)) * width;
    const colW = Math.max(1, width / Math.max(1, this.samples));

    t.copies.forEach((c, ci) => {
      const y = 8 + ci * (band + 3);
      ctx.fillStyle = ci === this.copy ? "#000000" : "#666666";
      ctx.fillText(`copy ${ci}`, 6, y + band - 2);
      let i = 0;
      while (i < this.samples) {
        const a = c.active[i];
        let j = i;
        while (j < this.samples && c.active[j] === a) j++;
        if (a >= 0) {
          ctx.fillStyle = colourOf(t.behaviours[a]);
          ctx.fillRect(X(i), y, Math.max(colW, X(j) - X(i)), band);
        }
        i = j;
      }
      if (ci === this.copy) {
        ctx.strokeStyle = "#000000";
        ctx.lineWidth = 1;
        ctx.strokeRect(left - 0.5, y - 0.5, width + 1, band + 1);
      }
      if (c.termination_step >= 0) {
        const x = X(Math.min(this.samples, c.termination_step / t.stride));
        this.mark(ctx, x, y + band / 2, c.termination);
      }
    });

    // utilities of the chosen copy
    const c = t.copies[this.copy];
    const end = Math.min(this.samples, this.last[this.copy]);
    let lo = Infinity;
    let hi = -Infinity;
    for (let i = 0; i < end; i++) for (const v of c.utilities[i]) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!(hi > lo)) { lo = -1; hi = 1; }
    const UY = (v) => utilTop + utilH - ((v - lo) / (hi - lo)) * utilH;
    ctx.strokeStyle = "#dddddd";
    ctx.lineWidth = 1;
    ctx.strokeRect(left, utilTop, width, utilH);
    if (lo < 0 && hi > 0) {
      ctx.beginPath();
      ctx.moveTo(left, UY(0));
      ctx.lineTo(left + width, UY(0));
      ctx.stroke();
    }
    ctx.fillStyle = "#444444";
    ctx.fillText("utility", 6, utilTop + 12);
    ctx.fillText(hi.toPrecision(3), 6, utilTop + 26);
    ctx.fillText(lo.toPrecision(3), 6, utilTop + utilH);
    t.behaviours.forEach((code, q) => {
      ctx.strokeStyle = colourOf(code);
      ctx.lineWidth = 1.3;
      ctx.beginPath();
      for (let i = 0; i < end; i++) {
        const p = [X(i), UY(c.utilities[i][q])];
        if (i) ctx.lineTo(...p);
        else ctx.moveTo(...p);
      }
      ctx.stroke();
    });

    // battery of the chosen copy
    const BY = (v) => battTop + battH - v * battH;
    ctx.strokeStyle = "#dddddd";
    ctx.strokeRect(left, battTop, width, battH);
    ctx.fillStyle = "#444444";
    ctx.fillText("battery", 6, battTop + 12);
    ctx.strokeStyle = "#000000";
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    for (let i = 0; i <= Math.min(this.frames - 1, this.last[this.copy]); i++) {
      const p = [X(i), BY(c.battery[i])];
      if (i) ctx.lineTo(...p);
      else ctx.moveTo(...p);
    }
    ctx.stroke();
    ctx.fillStyle = "#444444";
    ctx.fillText("0 s", left, height - 6);
    const total = `${(t.steps * t.dt_s).toFixed(1)} s`;
    ctx.fillText(total, left + width - ctx.measureText(total).width, height - 6);
    this.timelineLayer = layer;
  }

  drawCursor() {
    if (!this.timelineLayer) return;
    const ctx = this.timeline.getContext("2d");
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(this.timelineLayer, 0, 0);
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    const x = this.tl.left + (this.frame / Math.max(1, this.samples)) * this.tl.width;
    ctx.strokeStyle = "#d62728";
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(x, 2);
    ctx.lineTo(x, this.tl.height - 18);
    ctx.stroke();
  }
}
