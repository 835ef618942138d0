// /ws/stream: hello, samples (seq checked: a gap is drawn as a gap and counted), events.

import { token } from "./api.js";
import { $ } from "./dom.js";
import { addRows, clearBuffers, initCharts, layoutCharts, seedSoon } from "./charts.js";
import { RETRY_MAX_MS, RETRY_MIN_MS, state, SUBSCRIBE_HZ } from "./state.js";

function setConnection(connected) {
  const el = $("connection");
  el.dataset.connectionState = connected ? "connected" : "disconnected";
  el.textContent = connected ? "connected" : "disconnected";
}

export function connect({ onHello, onEvent, onSamples }) {
  const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws/stream" +
    (token() ? "?token=" + encodeURIComponent(token()) : "");
  const ws = new WebSocket(url);
  state.ws = ws;
  ws.onopen = () => {
    state.retryMs = RETRY_MIN_MS;
    state.reconnects = [];
    ws.send(JSON.stringify({ type: "subscribe", max_hz: SUBSCRIBE_HZ }));
  };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "hello") {
      if (state.sessionId !== msg.session_id) clearBuffers();
      state.sessionId = msg.session_id; state.rateHz = msg.rate_hz; state.lastSeq = null;
      state.streamRun = msg.run_id ?? null;
      state.liveColumns = msg.columns || [];
      // the charts follow the rig's columns (a run replayed in its own layout keeps its charts until it closes)
      if (!state.review && layoutCharts(state.liveColumns)) initCharts();
      clearBuffers();
      seedSoon();
      setConnection(true);
      onHello(msg);
    } else if (msg.type === "samples") {
      const gap = state.lastSeq !== null && msg.seq !== state.lastSeq + 1;
      if (gap) state.gaps += 1;
      state.lastSeq = msg.seq;
      addRows(msg.rows, gap, msg.run_id ?? null);
      onSamples(msg);
    } else if (msg.type === "event") {
      if (msg.event === "dropped") state.dropped += msg.messages;
      onEvent(msg);
    }
  };
  ws.onclose = () => {
    setConnection(false);
    state.ws = null;
    const delay = state.retryMs;          // backoff: 0.5, 1, 2, 3, 3, ... s until the server is back
    state.reconnects.push(delay);
    state.retryMs = Math.min(RETRY_MAX_MS, delay * 2);
    setTimeout(() => connect({ onHello, onEvent, onSamples }), delay);
  };
  ws.onerror = () => ws.close();
}
