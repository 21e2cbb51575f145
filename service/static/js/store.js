// The curve each tab shows now (kernel wire format, 2D control points), for the Revolve tab to use as a profile.

const curves = { nurbs: null, interpolation: null, approximation: null };
const listeners = new Set();
let latest = "nurbs";

export function setCurve(tab, curve) {
  curves[tab] = curve;
  if (curve) latest = tab;
  for (const listener of listeners) listener(tab, curve);
}

export function getCurve(tab) {
  return curves[tab];
}

export function latestTab() {
  return latest;
}

export function onCurve(listener) {
  listeners.add(listener);
}
