// The colormap of φ on the floor: the one of the figures and the report (recon::heat_color), which
// the server sends as its control points in serverInfo's metadata `colormap`. No DOM and no
// three.js here.

let stops = null;  // [[fraction, r, g, b], …] (sRGB in [0, 1]), fractions increasing from 0 to 1

// Takes the map from serverInfo metadata (a JSON string of [[fraction, r, g, b], …]). Throws, naming
// the key and its value, when it is missing or not such a list; the map is then unchanged.
export function setColormapFromServer(metadata) {
  const text = metadata?.colormap;
  let parsed = null;
  try {
    parsed = JSON.parse(text);
  } catch {
    // reported below
  }
  const isStop = (s) => Array.isArray(s) && s.length === 4 && s.every(Number.isFinite) && s.slice(1).every((c) => c >= 0 && c <= 1);
  const valid = Array.isArray(parsed) && parsed.length >= 2 && parsed.every(isStop) && parsed[0][0] === 0 &&
    parsed.at(-1)[0] === 1 && parsed.every((s, k) => k === 0 || s[0] > parsed[k - 1][0]);
  if (!valid) {
    const shown = typeof text === 'string' && text.length > 80 ? `${text.slice(0, 80)}…` : text;
    throw new Error(`serverInfo metadata colormap = ${JSON.stringify(shown)} is not a list of [fraction, r, g, b] ` +
      'with fractions rising from 0 to 1 and colours in [0, 1]');
  }
  stops = parsed;
  return stops;
}

export const hasColormap = () => stops !== null;

// [r, g, b] (sRGB in [0, 1]) at `fraction`: clamped to [0, 1], NaN as 1, as heat_color does.
// Throws before the server has sent the map.
export function heatColor(fraction) {
  if (stops === null) throw new Error('no colormap yet: serverInfo has not brought one');
  const f = Number.isNaN(fraction) ? 1 : Math.min(1, Math.max(0, fraction));
  let k = 1;
  while (k < stops.length - 1 && stops[k][0] < f) ++k;
  const [f0, ...c0] = stops[k - 1];
  const [f1, ...c1] = stops[k];
  const w = (f - f0) / (f1 - f0);
  return c0.map((a, i) => a + w * (c1[i] - a));
}
