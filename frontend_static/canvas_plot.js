// A small line-plot figure drawn with the canvas 2D context: a frame (the plot area) with
// borders for the axes, nice ticks, tick labels, axis labels, grid lines, HiDPI scaling, and
// two layers: a cached *base* (axes and any data that rarely changes, e.g. the originals, kept
// in an off-document canvas) and a *live* layer drawn over it on every paint (e.g. the model).
// A figure paints into a canvas it is given, at an offset, so that many figures can share one
// canvas (one compositor resource for the whole plot grid), or into a canvas of its own.
// Sizes in CSS px.

const STYLE = {
  tickFont: 9, // px
  labelFont: 10, // px
  axis: "#9aa3ad",
  tickText: "#4a5560",
  labelText: "#3b4652",
  grid: "#edf0f3",
  outline: "#d5dae0",
  background: null, // transparent: the figure shows its host's background
  tickOut: 4, // px outside the frame
};
const MANTISSAS = [1, 2, 5, 10];
const MINUS = "\u2212";

/**
 * Nice tick positions over [lo, hi]: a step of 1, 2 or 5 times a power of ten whose tick count
 * is closest to `desired` (ties: the finer step).
 * @returns {{step:number, ticks:number[]}}
 */
export function niceTicks(lo, hi, desired = 4) {
  const span = hi - lo;
  if (!(span > 0) || !Number.isFinite(span)) return { step: 1, ticks: Number.isFinite(lo) ? [lo] : [] };
  const mag = 10 ** Math.floor(Math.log10(span / desired));
  let step = mag;
  let best = Infinity;
  for (const m of MANTISSAS) {
    const s = m * mag;
    const miss = Math.abs(span / s - desired);
    if (miss < best - 1e-9) { best = miss; step = s; }
  }
  const ticks = [];
  const first = Math.ceil(lo / step - 1e-9);
  for (let i = first; i * step <= hi + step * 1e-9; i++) ticks.push(i * step);
  return { step, ticks };
}

/** A tick label: the decimals the step needs, a true minus sign, never "-0". */
export function tickText(v, step) {
  const decimals = Math.max(0, Math.min(6, -Math.floor(Math.log10(step) + 1e-9)));
  let s = v.toFixed(decimals);
  if (s.includes(".")) s = s.replace(/\.?0+$/, ""); // 1.0 -> 1, 0.50 -> 0.5
  if (Number(s) === 0) s = "0";
  return s.startsWith("-") ? MINUS + s.slice(1) : s;
}

export class CanvasFigure {
  /**
   * @param {object} o
   * @param {{left:number,right:number,top:number,bottom:number}} o.border  around the frame [px]
   * @param {string} o.xLabel
   * @param {string} o.yLabel
   * @param {string} o.font  CSS font family
   * @param {number} [o.desiredTicks]
   * @param {boolean} [o.ownCanvas]  make a canvas of its own (`canvas`, drawn by render())
   */
  constructor({ border, xLabel, yLabel, font, desiredTicks = 4, ownCanvas = false }) {
    this.border = border;
    this.xLabel = xLabel;
    this.yLabel = yLabel;
    this.font = font;
    this.desiredTicks = desiredTicks;
    this.canvas = null;
    if (ownCanvas) {
      this.canvas = document.createElement("canvas");
      this.canvas.setAttribute("role", "img");
    }
    this.base = document.createElement("canvas"); // off-document cache of the base layer
    this.frameWidth = 0;
    this.frameHeight = 0;
    this.dpr = 1;
    this.x = { start: 0, end: 1 };
    this.y = { start: 0, end: 1 };
    this.baseDirty = true;
    this.drawBaseData = null; // (ctx, fig) => void, clipped to the frame
  }

  /** Width and height of the whole figure [CSS px]. */
  get width() { return this.frameWidth + this.border.left + this.border.right; }
  get height() { return this.frameHeight + this.border.top + this.border.bottom; }

  /** The plot area's box inside the figure [CSS px]. */
  get box() {
    return { left: this.border.left, top: this.border.top, width: this.frameWidth, height: this.frameHeight };
  }

  /** A new plot-area size [CSS px]; an own canvas takes its CSS size at once (layout reads it). */
  setFrame(frameWidth, frameHeight) {
    if (frameWidth === this.frameWidth && frameHeight === this.frameHeight) return;
    this.frameWidth = frameWidth;
    this.frameHeight = frameHeight;
    if (this.canvas) {
      this.canvas.style.width = `${this.width}px`;
      this.canvas.style.height = `${this.height}px`;
    }
    this.baseDirty = true;
  }

  setRanges(x, y) {
    this.x = { start: x.start, end: x.end };
    this.y = { start: y.start, end: y.end };
    this.baseDirty = true;
  }

  setLabels(xLabel, yLabel) {
    if (xLabel === this.xLabel && yLabel === this.yLabel) return;
    this.xLabel = xLabel;
    this.yLabel = yLabel;
    this.baseDirty = true;
  }

  /** Figure x [CSS px] of data abscissa v. */
  sx(v) { return this.border.left + ((v - this.x.start) / (this.x.end - this.x.start)) * this.frameWidth; }

  /** Figure y [CSS px] of data ordinate v. */
  sy(v) { return this.border.top + (1 - (v - this.y.start) / (this.y.end - this.y.start)) * this.frameHeight; }

  /** Draw into an own canvas (ownCanvas): the base and `drawLive(ctx, fig)` over it. */
  render(drawLive, dpr = window.devicePixelRatio || 1) {
    const c = this.canvas;
    const w = Math.max(1, Math.round(this.width * dpr));
    const h = Math.max(1, Math.round(this.height * dpr));
    if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
    const ctx = c.getContext("2d");
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, w, h);
    this.paint(ctx, 0, 0, dpr, drawLive);
  }

  /**
   * Paint the figure into `ctx` with its top left corner at (ox, oy) [CSS px of that canvas]:
   * the cached base (redrawn first when dirty), then `drawLive(ctx, fig)` clipped to the
   * frame, in figure coordinates. The caller clears the area first.
   */
  paint(ctx, ox, oy, dpr, drawLive) {
    if (this.frameWidth <= 0 || this.frameHeight <= 0) return;
    if (dpr !== this.dpr) { this.dpr = dpr; this.baseDirty = true; }
    const w = Math.max(1, Math.round(this.width * dpr));
    const h = Math.max(1, Math.round(this.height * dpr));
    if (this.base.width !== w || this.base.height !== h) {
      this.base.width = w;
      this.base.height = h;
      this.baseDirty = true;
    }
    if (this.baseDirty) this._drawBase();
    const dx = Math.round(ox * dpr);
    const dy = Math.round(oy * dpr);
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(this.base, dx, dy);
    if (!drawLive) return;
    ctx.setTransform(dpr, 0, 0, dpr, dx, dy);
    ctx.save();
    this._clipFrame(ctx);
    drawLive(ctx, this);
    ctx.restore();
  }

  _clipFrame(ctx) {
    const b = this.border;
    ctx.beginPath();
    ctx.rect(b.left, b.top, this.frameWidth, this.frameHeight);
    ctx.clip();
  }

  _drawBase() {
    this.baseDirty = false;
    const ctx = this.base.getContext("2d");
    const { left, top } = this.border;
    const fw = this.frameWidth;
    const fh = this.frameHeight;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, this.base.width, this.base.height);
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    if (STYLE.background) {
      ctx.fillStyle = STYLE.background;
      ctx.fillRect(0, 0, this.width, this.height);
    }
    const xt = niceTicks(this.x.start, this.x.end, this.desiredTicks);
    const yt = niceTicks(this.y.start, this.y.end, this.desiredTicks);
    // grid lines (on whole pixels + 0.5: crisp 1 px lines)
    ctx.lineWidth = 1;
    ctx.strokeStyle = STYLE.grid;
    ctx.beginPath();
    for (const v of xt.ticks) { const px = Math.round(this.sx(v)) + 0.5; ctx.moveTo(px, top); ctx.lineTo(px, top + fh); }
    for (const v of yt.ticks) { const py = Math.round(this.sy(v)) + 0.5; ctx.moveTo(left, py); ctx.lineTo(left + fw, py); }
    ctx.stroke();
    // the base data (e.g. the originals), clipped to the frame
    if (this.drawBaseData) {
      ctx.save();
      this._clipFrame(ctx);
      this.drawBaseData(ctx, this);
      ctx.restore();
    }
    // the frame's outline, then the axes (left and bottom) with outward ticks
    ctx.lineWidth = 1;
    ctx.strokeStyle = STYLE.outline;
    ctx.strokeRect(left + 0.5, top + 0.5, fw - 1, fh - 1);
    ctx.strokeStyle = STYLE.axis;
    ctx.beginPath();
    ctx.moveTo(left - 0.5, top);
    ctx.lineTo(left - 0.5, top + fh + 0.5);
    ctx.lineTo(left + fw, top + fh + 0.5);
    for (const v of xt.ticks) {
      const px = Math.round(this.sx(v)) + 0.5;
      ctx.moveTo(px, top + fh); ctx.lineTo(px, top + fh + STYLE.tickOut);
    }
    for (const v of yt.ticks) {
      const py = Math.round(this.sy(v)) + 0.5;
      ctx.moveTo(left, py); ctx.lineTo(left - STYLE.tickOut, py);
    }
    ctx.stroke();
    // tick labels
    ctx.fillStyle = STYLE.tickText;
    ctx.font = `${STYLE.tickFont}px ${this.font}`;
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (const v of xt.ticks) ctx.fillText(tickText(v, xt.step), this.sx(v), top + fh + STYLE.tickOut + 2);
    ctx.textAlign = "right";
    ctx.textBaseline = "middle";
    for (const v of yt.ticks) ctx.fillText(tickText(v, yt.step), left - STYLE.tickOut - 2, this.sy(v));
    // axis labels: x centred under the frame, y rotated, centred beside it
    ctx.fillStyle = STYLE.labelText;
    ctx.font = `${STYLE.labelFont}px ${this.font}`;
    ctx.textAlign = "center";
    ctx.textBaseline = "bottom";
    ctx.fillText(this.xLabel, left + fw / 2, this.height - 2);
    ctx.save();
    ctx.translate(2, top + fh / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textBaseline = "top";
    ctx.fillText(this.yLabel, 0, 0);
    ctx.restore();
  }
}

/** A polyline through (xs[i], ys[i]) in data units (the path only; the caller strokes). */
export function tracePath(ctx, fig, xs, ys) {
  const n = Math.min(xs.length, ys.length);
  if (!n) return;
  const ax = fig.frameWidth / (fig.x.end - fig.x.start);
  const bx = fig.border.left - fig.x.start * ax;
  const ay = -fig.frameHeight / (fig.y.end - fig.y.start);
  const by = fig.border.top + fig.frameHeight - fig.y.start * ay;
  ctx.moveTo(xs[0] * ax + bx, ys[0] * ay + by);
  for (let i = 1; i < n; i++) ctx.lineTo(xs[i] * ax + bx, ys[i] * ay + by);
}
