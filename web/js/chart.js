// The J(t) strip chart on a 2D canvas: the last `span` seconds, y scaled to the values shown.
export class StripChart {
  constructor(canvas, { span = 120, label = 'J' } = {}) {
    this.canvas = canvas;
    this.context = canvas.getContext('2d');
    this.span = span;
    this.label = label;
    this.points = [];  // [t, value]
  }

  push(t, value) {
    if (!Number.isFinite(t) || !Number.isFinite(value)) return;
    const last = this.points[this.points.length - 1];
    if (last && t < last[0]) this.points = [];  // the mission restarted
    this.points.push([t, value]);
    while (this.points.length > 2 && this.points[0][0] < t - this.span) this.points.shift();
  }

  draw() {
    const { canvas, context: g, points } = this;
    const width = canvas.width, height = canvas.height, pad = 6;
    g.clearRect(0, 0, width, height);
    g.fillStyle = 'rgba(0, 0, 0, 0.35)';
    g.fillRect(0, 0, width, height);
    g.font = '11px sans-serif';
    g.fillStyle = '#cfd6dd';
    if (points.length < 2) {
      g.fillText(`${this.label}(t): waiting`, pad, 14);
      return;
    }
    let lo = Infinity, hi = -Infinity;
    for (const [, v] of points) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) { hi += 0.5; lo -= 0.5; }
    const t1 = points[points.length - 1][0], t0 = Math.max(points[0][0], t1 - this.span);
    const x = (t) => pad + (width - 2 * pad) * (t - t0) / Math.max(t1 - t0, 1e-9);
    const y = (v) => height - pad - (height - 2 * pad - 14) * (v - lo) / (hi - lo);
    g.strokeStyle = '#7fd1ff';
    g.lineWidth = 1.5;
    g.beginPath();
    points.forEach(([t, v], i) => (i === 0 ? g.moveTo(x(t), y(v)) : g.lineTo(x(t), y(v))));
    g.stroke();
    const current = points[points.length - 1][1];
    g.fillText(`${this.label}(t) = ${current.toPrecision(5)}   [${lo.toPrecision(3)}, ${hi.toPrecision(3)}]   t = ${t1.toFixed(1)} s`, pad, 14);
  }
}
