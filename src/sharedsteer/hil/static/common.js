// Shared by the driver view and the operator page: the websocket to the simulator.
// Messages are described in sharedsteer/hil/server.py and docs/simulator.md.
"use strict";
window.sharedsteer = { frames: 0, beeps: 0, messages: 0, scene: null, frame: null, status: null, error: null,
                       errors: 0, closed: null };

function sharedsteerConnect(onMessage) {
  // the token of the printed URL came back as a cookie with the page; the websocket sends it
  const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws";
  let ws = null;
  function open() {
    ws = new WebSocket(url);
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      window.sharedsteer.messages += 1;
      if (m.type === "scene") window.sharedsteer.scene = m;
      else if (m.type === "frame") window.sharedsteer.frame = m;
      else if (m.type === "status") window.sharedsteer.status = m;
      else if (m.type === "error") { window.sharedsteer.error = m; window.sharedsteer.errors += 1; }
      onMessage(m);
    };
    // the simulator restarted or a run ended: reconnect; refused (too many browsers): later
    ws.onclose = (ev) => {
      window.sharedsteer.closed = { code: ev.code, reason: ev.reason };
      setTimeout(open, ev.code === 1013 ? 5000 : 500);
    };
  }
  open();
  return { send: (obj) => { if (ws && ws.readyState === 1) ws.send(JSON.stringify(obj)); } };
}
