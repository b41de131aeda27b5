// One share of the template's vertices, evaluated by the library (pkg/) off the page's main
// thread: the page starts one worker a core and sends each slider change to all of them.
import init, { Viewer } from './pkg/find_web.js';

let viewer = null;

self.onmessage = async (e) => {
  const m = e.data;
  try {
    if (m.type === 'load') {
      await init();
      viewer = new Viewer(m.config, m.weights, m.frame, m.latents, m.template, m.start, m.end);
      const positions = viewer.positions(), colours = viewer.colours();
      self.postMessage({ type: 'ready', positions, colours }, [positions.buffer, colours.buffer]);
    } else if (m.type === 'eval') {
      const t0 = performance.now();
      const s = m.sigmas;
      const changed = viewer.set_sigmas(Float32Array.from(s.shape), Float32Array.from(s.pose), Float32Array.from(s.texture));
      const reply = { type: 'result', id: m.id, ms: performance.now() - t0 };
      const transfer = [];
      if (changed & 1) transfer.push((reply.positions = viewer.positions()).buffer);
      if (changed & 2) transfer.push((reply.colours = viewer.colours()).buffer);
      self.postMessage(reply, transfer);
    }
  } catch (err) {
    self.postMessage({ type: 'error', id: m.id, message: String(err.message || err) });
  }
};
