// The original-vs-model grid (5 fingers x 3 coordinates, BokehJS) and the replay timeline.
//
// Figures are built once; a refit only assigns `source.data` (typed arrays). Every subplot has
// a fixed frame size, so the plot-area pixel geometry is known and the playback cursor is an
// absolutely positioned HTML line moved with a CSS transform (no Bokeh redraw).

export const FINGERS = ["index", "middle", "ring", "pinkie", "thumb"];
export const COORDS = ["x", "y", "z"];
const RED = "#d62728";
const BLUE = "#1f4fbf";
const MM = 1000; // the API's metres, plotted in millimetres
// the figures' minimum borders around the plot area (the axis labels need the left and bottom)
export const BORDER = { left: 58, right: 10, top: 6, bottom: 34 };

/** Resolve after the paint that follows the current frame: two requestAnimationFrames. */
export function afterPaint() {
  return new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(resolve)));
}

function styleFigure(fig) {
  for (const axis of [...fig.xaxis, ...fig.yaxis]) {
    axis.major_label_text_font_size = "9px";
    axis.axis_label_text_font_size = "10px";
    axis.axis_label_text_font_style = "normal";
    axis.axis_label_text_color = "#3b4652";
    axis.axis_label_standoff = 2;
    axis.axis_line_color = "#9aa3ad";
    axis.major_tick_line_color = "#9aa3ad";
    axis.minor_tick_line_color = null;
    axis.major_label_text_color = "#4a5560";
    axis.ticker.desired_num_ticks = 4;
  }
  for (const grid of [...fig.xgrid, ...fig.ygrid]) grid.grid_line_color = "#edf0f3";
  fig.outline_line_color = "#d5dae0";
}

/** The x axis label: the normalised time steps 1..N. */
const xLabel = (n) => `time step (1..${n})`;

function frameBox(view, fallback) {
  try {
    const bb = view.frame.bbox;
    if (bb && bb.width > 0) return { left: bb.left, top: bb.top, width: bb.width, height: bb.height };
  } catch (_) { /* older BokehJS: use the configured borders */ }
  return fallback;
}

/** A flat Float64Array of column k of a nested (n, 3) list, scaled. */
function column(rows, k, scale) {
  const n = rows.length;
  const out = new Float64Array(n);
  for (let i = 0; i < n; i++) out[i] = rows[i][k] * scale;
  return out;
}

export class PlotGrid {
  /**
   * @param {HTMLElement} container  the #plots element
   * @param {{frameWidth:number, frameHeight:number}} size  plot-area size [px]
   */
  constructor(container, size) {
    this.container = container;
    this.frameWidth = size.frameWidth;
    this.frameHeight = size.frameHeight;
    this.cells = []; // index f*3+k: {el, cursor, box, x_range, y_range, orig, model, centres}
    this.grid = null; // Float64Array of the model's abscissa (shared by the 15 model lines)
    this.steps = null;
    this.xStart = 1;
    this.xEnd = 33;
    this.cursorX = 1;
  }

  /** Build the 15 figures (once) and measure their frames. */
  async build() {
    const P = Bokeh.Plotting;
    const frag = document.createDocumentFragment();
    const shows = [];
    for (let f = 0; f < FINGERS.length; f++) {
      const row = document.createElement("div");
      row.className = "plots-row";
      row.dataset.finger = FINGERS[f];
      const label = document.createElement("div");
      label.className = "finger-label";
      label.textContent = FINGERS[f];
      row.appendChild(label);
      for (let k = 0; k < COORDS.length; k++) {
        const el = document.createElement("div");
        el.className = "plot";
        el.dataset.finger = FINGERS[f];
        el.dataset.coord = COORDS[k];
        el.dataset.centres = "0";
        const host = document.createElement("div");
        host.className = "plot-host";
        const overHost = document.createElement("div");
        overHost.className = "plot-overlay";
        const cursor = document.createElement("div");
        cursor.className = "cursor";
        el.append(host, overHost, cursor);
        row.appendChild(el);

        // base figure: axes, grid and the originals (repainted only when the selection changes)
        const x_range = new Bokeh.Range1d({ start: this.xStart, end: this.xEnd });
        const y_range = new Bokeh.Range1d({ start: 0, end: 1 });
        const fig = P.figure({
          frame_width: this.frameWidth,
          frame_height: this.frameHeight,
          min_border_left: BORDER.left,
          min_border_right: BORDER.right,
          min_border_top: BORDER.top,
          min_border_bottom: BORDER.bottom,
          x_range,
          y_range,
          x_axis_label: xLabel(33),
          y_axis_label: `${FINGERS[f]} ${COORDS[k]} [mm]`,
          title: null,
          tools: "",
          toolbar_location: null,
          background_fill_color: "#ffffff",
          border_fill_color: null,
        });
        styleFigure(fig);
        const orig = new Bokeh.ColumnDataSource({ data: { xs: [], ys: [] } });
        fig.multi_line({ xs: { field: "xs" }, ys: { field: "ys" }, source: orig,
          line_color: RED, line_alpha: 0.45, line_width: 1 });
        // overlay figure over the base's frame: the model and its time centres, no axes, so a
        // refit repaints only three small glyphs per subplot
        const ox_range = new Bokeh.Range1d({ start: this.xStart, end: this.xEnd });
        const oy_range = new Bokeh.Range1d({ start: 0, end: 1 });
        const over = P.figure({
          frame_width: this.frameWidth,
          frame_height: this.frameHeight,
          min_border: 0, min_border_left: 0, min_border_right: 0, min_border_top: 0, min_border_bottom: 0,
          x_range: ox_range,
          y_range: oy_range,
          x_axis_type: null,
          y_axis_type: null,
          title: null,
          tools: "",
          toolbar_location: null,
          background_fill_color: null,
          border_fill_color: null,
          outline_line_color: null,
        });
        const model = new Bokeh.ColumnDataSource({ data: { x: [], y: [] } });
        // one scatter for both marks of a time centre: a circle on the curve (first c rows) and
        // a vertical dash at the bottom of the frame (last c rows)
        const centres = new Bokeh.ColumnDataSource({ data: { x: [], y: [], marker: [], angle: [], size: [] } });
        over.line({ x: { field: "x" }, y: { field: "y" }, source: model,
          line_color: BLUE, line_width: 2.2 });
        over.scatter({ x: { field: "x" }, y: { field: "y" }, source: centres,
          marker: { field: "marker" }, angle: { field: "angle" }, size: { field: "size" },
          fill_color: "#ffffff", line_color: BLUE, line_width: 1.6 });
        const cell = { el, host, overHost, cursor, fig, over, x_range, y_range, ox_range, oy_range,
          orig, model, centres, box: null };
        this.cells.push(cell);
        shows.push([fig, host, cell, "view"], [over, overHost, cell, "overView"]);
      }
      frag.appendChild(row);
    }
    this.container.replaceChildren(frag);
    this.container.classList.remove("loading");
    await Promise.all(shows.map(async ([fig, host, cell, key]) => {
      cell[key] = await P.show(fig, host);
    }));
    await afterPaint();
    this.unfocusable();
    this.measure();
  }

  /** Take the figures' drawing areas out of the tab order: they offer nothing to do by key. */
  unfocusable() {
    const out = (root) => {
      for (const el of root.querySelectorAll("[tabindex], canvas")) {
        if (el.getAttribute("tabindex") !== "-1") el.setAttribute("tabindex", "-1");
      }
      for (const el of root.querySelectorAll("*")) if (el.shadowRoot) out(el.shadowRoot);
    };
    out(this.container);
  }

  /** The frames' widths and heights [px] now (plot area, what a resize sets). */
  get size() {
    return { frameWidth: this.frameWidth, frameHeight: this.frameHeight };
  }

  /**
   * The borders each subplot adds around its plot area [px], as drawn (the axis labels and
   * tick labels decide them): {x, y}; the configured minimum borders before the first paint.
   */
  chrome() {
    const cell = this.cells[0];
    if (cell && cell.el.offsetWidth > 0 && cell.box) {
      return { x: cell.el.offsetWidth - this.frameWidth, y: cell.el.offsetHeight - this.frameHeight };
    }
    return { x: BORDER.left + BORDER.right + 2, y: BORDER.top + BORDER.bottom + 2 };
  }

  /**
   * Give every subplot a new plot-area size (a resized window): the figures lay out again,
   * then the frames are measured and the cursors placed. Resolves after the paint.
   */
  async resize({ frameWidth, frameHeight }) {
    if (frameWidth === this.frameWidth && frameHeight === this.frameHeight) return false;
    this.frameWidth = frameWidth;
    this.frameHeight = frameHeight;
    for (const cell of this.cells) {
      cell.fig.setv({ frame_width: frameWidth, frame_height: frameHeight });
      cell.over.setv({ frame_width: frameWidth, frame_height: frameHeight });
    }
    await Promise.all([this.painted(true), afterPaint()]);
    await afterPaint();
    this.unfocusable();
    this.measure();
    return true;
  }

  /** Read each subplot's frame (plot-area) box and place its cursor line. */
  measure() {
    const fallback = { left: BORDER.left, top: BORDER.top, width: this.frameWidth, height: this.frameHeight };
    for (const cell of this.cells) {
      cell.box = frameBox(cell.view, fallback);
      const st = cell.cursor.style;
      st.top = `${cell.box.top}px`;
      st.height = `${cell.box.height}px`;
      st.left = `${cell.box.left}px`;
      const ov = cell.overHost.style;
      ov.left = `${cell.box.left}px`;
      ov.top = `${cell.box.top}px`;
    }
    this.moveCursor(this.cursorX);
  }

  /**
   * New demonstrations: fix every subplot's ranges from the originals and draw them.
   * @param plot the API's `plot` with `originals` (D, 5, N, 3) [m] and `steps` (N,)
   */
  setOriginals(plot) {
    const steps = Float64Array.from(plot.steps);
    this.steps = steps;
    const n = steps.length;
    this.xStart = steps[0] - 0.4;
    this.xEnd = steps[n - 1] + 0.4;
    const demos = plot.originals;
    if (n !== this.labelledSteps) {
      this.labelledSteps = n;
      for (const cell of this.cells) for (const axis of cell.fig.xaxis) axis.axis_label = xLabel(n);
    }
    for (let f = 0; f < FINGERS.length; f++) {
      for (let k = 0; k < COORDS.length; k++) {
        const cell = this.cells[f * 3 + k];
        const xs = new Array(demos.length);
        const ys = new Array(demos.length);
        let lo = Infinity;
        let hi = -Infinity;
        for (let d = 0; d < demos.length; d++) {
          const y = column(demos[d][f], k, MM);
          for (let i = 0; i < y.length; i++) {
            if (y[i] < lo) lo = y[i];
            if (y[i] > hi) hi = y[i];
          }
          xs[d] = steps;
          ys[d] = y;
        }
        if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
        // a flat panel (e.g. the middle finger's y) says so in its tooltip rather than look broken
        const tip = hi - lo < 0.5 ? `${FINGERS[f]} ${COORDS[k]} stays at ${((hi + lo) / 2).toFixed(1)} mm in these`
          + " demonstrations: this fingertip does not move along this axis" : "";
        if (cell.el.title !== tip) cell.el.title = tip;
        const span = Math.max(hi - lo, 2); // at least 2 mm tall
        const mid = (hi + lo) / 2;
        const yr = { start: mid - 0.62 * span, end: mid + 0.58 * span };
        const xr = { start: this.xStart, end: this.xEnd };
        cell.y_range.setv(yr);
        cell.x_range.setv(xr);
        cell.oy_range.setv(yr);
        cell.ox_range.setv(xr);
        cell.orig.data = { xs, ys };
      }
    }
  }

  /**
   * A new model: its curves (5, G, 3) on the grid and its time centres (5, c).
   * @returns {number[]} the number of time centres drawn per finger
   */
  setModel(plot) {
    const g = plot.grid;
    if (!this.grid || this.grid.length !== g.length || this.grid[0] !== g[0]
        || this.grid[g.length - 1] !== g[g.length - 1]) {
      this.grid = Float64Array.from(g);
    }
    const grid = this.grid;
    const G = grid.length;
    const g0 = grid[0];
    const gscale = (G - 1) / (grid[G - 1] - g0 || 1);
    const counts = [];
    for (let f = 0; f < FINGERS.length; f++) {
      const curve = plot.model[f];
      const tc = plot.time_centers[f] || [];
      const c = tc.length;
      for (let k = 0; k < COORDS.length; k++) {
        const cell = this.cells[f * 3 + k];
        const y = column(curve, k, MM);
        const cx = new Float64Array(2 * c);
        const cy = new Float64Array(2 * c);
        const lo = cell.y_range.start;
        const tickY = lo + 0.035 * (cell.y_range.end - lo);
        for (let i = 0; i < c; i++) {
          const u = Math.min(Math.max((tc[i] - g0) * gscale, 0), G - 1);
          const j = Math.min(Math.floor(u), G - 2);
          const w = u - j;
          cx[i] = tc[i];
          cy[i] = y[j] * (1 - w) + y[j + 1] * w;
          cx[c + i] = tc[i];
          cy[c + i] = tickY;
        }
        cell.model.data = { x: grid, y };
        cell.centres.data = { x: cx, y: cy, ...this._marks(c) };
      }
      counts.push(c);
    }
    return counts;
  }

  /**
   * Resolves once BokehJS has finished its own asynchronous work for the data assigned so
   * far (each view's `ready`: the promises the view awaits). This is no paint guarantee:
   * Bokeh's paints are throttled (one per 1/60 s); the paint guarantee comes from
   * afterPaint() (two animation frames), which the page awaits as well before it counts a
   * redraw as done.
   * @param {boolean} base  wait for the base figures too (new originals and ranges)
   */
  painted(base = false) {
    const views = [];
    for (const cell of this.cells) {
      if (cell.overView) views.push(cell.overView.ready);
      if (base && cell.view) views.push(cell.view.ready);
    }
    return Promise.all(views);
  }

  /** The constant columns of the time-centre marks for c centres (cached per c). */
  _marks(c) {
    this._markCache = this._markCache || new Map();
    let m = this._markCache.get(c);
    if (!m) {
      const marker = new Array(2 * c);
      const angle = new Float64Array(2 * c);
      const size = new Float64Array(2 * c);
      for (let i = 0; i < c; i++) {
        marker[i] = "circle"; size[i] = 6;
        marker[c + i] = "dash"; angle[c + i] = Math.PI / 2; size[c + i] = 9;
      }
      m = { marker, angle, size };
      this._markCache.set(c, m);
    }
    return m;
  }

  /** Mark each subplot with the number of time centres drawn (data-centres). */
  markCentres(counts) {
    for (let f = 0; f < counts.length; f++) {
      const v = String(counts[f]);
      for (let k = 0; k < COORDS.length; k++) {
        const el = this.cells[f * 3 + k].el;
        if (el.dataset.centres !== v) el.dataset.centres = v;
      }
    }
  }

  /** Move the playback cursor of every subplot to abscissa x (normalised step). */
  moveCursor(x) {
    this.cursorX = x;
    const frac = (x - this.xStart) / (this.xEnd - this.xStart);
    for (const cell of this.cells) {
      if (!cell.box) continue;
      const px = Math.min(Math.max(frac, 0), 1) * cell.box.width;
      cell.cursor.style.transform = `translateX(${px.toFixed(1)}px)`;
    }
  }
}

// ------------------------------------------------------------------ the replay timeline
const FINGER_COLORS = ["#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#ff7f0e"];

/** Finger closure over a replay: the mean of each finger's joint angles [deg], (5 x m). */
function closure(q, fingerJoints) {
  const m = q.length;
  const out = FINGERS.map(() => new Float64Array(m));
  const toDeg = 180 / Math.PI;
  for (let f = 0; f < FINGERS.length; f++) {
    const idx = fingerJoints[f];
    const row = out[f];
    for (let i = 0; i < m; i++) {
      let s = 0;
      for (const j of idx) s += q[i][j];
      row[i] = (s / idx.length) * toDeg;
    }
  }
  return out;
}

/** Joint indices per finger from the API's joint_names (prefix before '_'), else 4 per finger. */
export function fingerJointIndex(jointNames) {
  const idx = FINGERS.map(() => []);
  (jointNames || []).forEach((name, j) => {
    const f = FINGERS.findIndex((fn) => name.toLowerCase().startsWith(fn));
    if (f >= 0) idx[f].push(j);
  });
  if (idx.some((a) => a.length === 0)) return FINGERS.map((_, f) => [0, 1, 2, 3].map((j) => f * 4 + j));
  return idx;
}

export class ReplayTimeline {
  constructor(host) {
    this.host = host;
    this.cell = null;
  }

  async ensure(width) {
    if (this.cell) return;
    const P = Bokeh.Plotting;
    const x_range = new Bokeh.Range1d({ start: 0, end: 1 });
    const y_range = new Bokeh.Range1d({ start: 0, end: 90 });
    const fig = P.figure({
      frame_width: Math.max(200, width - 60), frame_height: 110,
      min_border_left: 40, min_border_right: 10, min_border_top: 6, min_border_bottom: 30,
      x_range, y_range, tools: "", toolbar_location: null,
      x_axis_label: "time [s]", y_axis_label: "closure [°]",
    });
    styleFigure(fig);
    for (const axis of [...fig.xaxis, ...fig.yaxis]) axis.axis_label_text_font_size = "10px";
    const lines = new Bokeh.ColumnDataSource({ data: { xs: [], ys: [], color: [] } });
    const marks = new Bokeh.ColumnDataSource({ data: { x: [], y: [], color: [] } });
    fig.multi_line({ xs: { field: "xs" }, ys: { field: "ys" }, line_color: { field: "color" },
      source: lines, line_width: 1.8 });
    fig.scatter({ x: { field: "x" }, y: { field: "y" }, source: marks, marker: "diamond",
      size: 11, fill_color: { field: "color" }, line_color: "#222" });
    const wrap = document.createElement("div");
    wrap.className = "timeline"; // not `.plot`: that class is the 15 subplots' (the tests count them)
    const plotHost = document.createElement("div");
    const cursor = document.createElement("div");
    cursor.className = "cursor";
    wrap.append(plotHost, cursor);
    this.host.replaceChildren(wrap);
    const view = await P.show(fig, plotHost);
    await afterPaint();
    const box = frameBox(view, { left: 40, top: 6, width: fig.frame_width, height: 110 });
    Object.assign(cursor.style, { left: `${box.left}px`, top: `${box.top}px`, height: `${box.height}px` });
    this.cell = { fig, x_range, y_range, lines, marks, cursor, box };
  }

  /** Draw a replay: finger closures over time and a marker at each finger's contact. */
  async show(replay, width) {
    await this.ensure(width);
    const t = Float64Array.from(replay.t);
    const curves = closure(replay.q, fingerJointIndex(replay.joint_names));
    let lo = Infinity;
    let hi = -Infinity;
    for (const c of curves) for (let i = 0; i < c.length; i++) { lo = Math.min(lo, c[i]); hi = Math.max(hi, c[i]); }
    if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
    const pad = Math.max(hi - lo, 1) * 0.1;
    const { x_range, y_range, lines, marks } = this.cell;
    // a replay of one sample (or none) spans no time: a 1 s range from its start, never inverted
    const start = t.length ? t[0] : 0;
    const end = t.length > 1 && t[t.length - 1] > start ? t[t.length - 1] : start + 1;
    x_range.setv({ start, end });
    y_range.setv({ start: lo - pad, end: hi + pad });
    lines.data = { xs: curves.map(() => t), ys: curves, color: FINGER_COLORS.slice() };
    const mx = [];
    const my = [];
    const mc = [];
    FINGERS.forEach((finger, f) => {
      const tc = replay.contact_time_s ? replay.contact_time_s[finger] : null;
      if (tc === null || tc === undefined || !t.length) return;
      let i = 0;
      while (i < t.length - 1 && t[i] < tc) i++;
      mx.push(tc);
      my.push(curves[f][i]);
      mc.push(FINGER_COLORS[f]);
    });
    marks.data = { x: mx, y: my, color: mc };
  }

  /** Move the cursor to time t [s] (null hides it). */
  moveCursor(t) {
    const cell = this.cell;
    if (!cell) return;
    if (t === null) { cell.cursor.style.display = "none"; return; }
    cell.cursor.style.display = "";
    const frac = (t - cell.x_range.start) / ((cell.x_range.end - cell.x_range.start) || 1);
    cell.cursor.style.transform = `translateX(${(Math.min(Math.max(frac, 0), 1) * cell.box.width).toFixed(1)}px)`;
  }
}

export const FINGER_COLOR = Object.fromEntries(FINGERS.map((f, i) => [f, FINGER_COLORS[i]]));
