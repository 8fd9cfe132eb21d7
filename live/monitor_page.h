// The monitor page vbl live serves at /: the images refresh a few times a second, the numbers
// come from /api/stats (the same JSON scripts poll). Plain HTML and JavaScript, no framework.
#pragma once

namespace vbl::live {

inline constexpr const char* kMonitorPage = R"HTML(<!doctype html>
<html><head><meta charset="utf-8"><title>vbl live</title>
<style>
body{font:13px system-ui,sans-serif;background:#111;color:#ddd;margin:12px}
h1{font-size:16px;margin:0 0 8px}
.row{display:flex;gap:12px;flex-wrap:wrap}
figure{margin:0}figcaption{color:#999;margin:2px 0}
img{background:#000;max-width:100%;display:block}
table{border-collapse:collapse;margin-top:10px}td,th{padding:3px 8px;border-bottom:1px solid #333;text-align:right}
th{color:#999;font-weight:normal}.lost{color:#f55}canvas{background:#000}
#summary span{margin-right:14px}
</style></head><body>
<h1>vbl live</h1>
<div id="summary"><span id="fps">-</span><span id="latency">-</span><span id="drops">-</span><span id="frame">-</span><span id="ball">-</span></div>
<div class="row">
<figure><figcaption>composite</figcaption><img id="composite" width="640"></figure>
<figure><figcaption>merged probe, tracked ball</figcaption><img id="probe" width="320"></figure>
<figure><figcaption>lat-long map, exposure (stops from 18% grey, -8 .. +8)</figcaption><img id="map" width="480"></figure>
</div>
<table id="sensors"><thead><tr><th>sensor</th><th>fps</th><th>frames</th><th>clipped %</th><th>below floor %</th><th>histogram (log2 raw)</th><th>state</th></tr></thead><tbody></tbody></table>
<table id="stages"><thead><tr><th>stage</th><th>ms a frame</th><th>share</th></tr></thead><tbody></tbody></table>
<script>
const token = new URLSearchParams(location.search).get("token");
const q = token ? "token=" + encodeURIComponent(token) + "&" : "";
function refresh(id, path) {
  const img = document.getElementById(id), next = new Image();
  next.onload = () => { img.src = next.src; img.dataset.loads = (+(img.dataset.loads || 0) + 1); };
  next.src = path + "?" + q + "t=" + Date.now();
}
function histogram(canvas, bins) {
  const g = canvas.getContext("2d"), w = canvas.width, h = canvas.height, top = Math.max(...bins, 1e-9);
  g.clearRect(0, 0, w, h); g.fillStyle = "#8cf";
  bins.forEach((v, i) => { const bh = h * v / top; g.fillRect(i * w / bins.length, h - bh, w / bins.length - 1, bh); });
}
async function stats() {
  try {
    const s = await (await fetch("/api/stats?" + q + "t=" + Date.now())).json();
    document.getElementById("fps").textContent = s.fps.toFixed(1) + " composites/s";
    document.getElementById("latency").textContent = "latency " + s.latency_p50_ms.toFixed(0) + " ms (p95 " + s.latency_p95_ms.toFixed(0) + ")";
    document.getElementById("drops").textContent = s.preview_drops + " preview drops, " + s.record_drops + " record drops, " + s.incomplete_groups + " incomplete groups";
    document.getElementById("frame").textContent = "frame " + s.frame;
    document.getElementById("ball").textContent = s.ball.found ? "ball at " + s.ball.cx.toFixed(1) + ", " + s.ball.cy.toFixed(1) : "ball lost";
    const body = document.querySelector("#sensors tbody");
    s.sensors.forEach((x, i) => {
      let row = body.rows[i];
      if (!row) { row = body.insertRow(); for (let c = 0; c < 7; ++c) row.insertCell(); row.cells[5].innerHTML = '<canvas width="160" height="28"></canvas>'; }
      row.dataset.sensor = x.id;
      row.cells[0].textContent = x.id; row.cells[1].textContent = x.fps.toFixed(1); row.cells[2].textContent = x.frames;
      row.cells[3].textContent = x.clipped_pct.toFixed(2); row.cells[4].textContent = x.below_floor_pct.toFixed(2);
      histogram(row.cells[5].firstChild, x.histogram);
      row.cells[6].textContent = x.lost ? "lost: " + x.lost_reason : "streaming"; row.className = x.lost ? "lost" : "";
    });
    const st = document.querySelector("#stages tbody"); st.innerHTML = "";
    for (const [name, v] of Object.entries(s.stages)) { const r = st.insertRow(); r.insertCell().textContent = name; r.insertCell().textContent = v.ms.toFixed(1); r.insertCell().textContent = (100 * v.share).toFixed(0) + "%"; }
    document.body.dataset.composites = s.composites;
  } catch (e) { document.getElementById("fps").textContent = "no connection"; }
}
setInterval(() => { refresh("composite", "/composite.jpg"); refresh("probe", "/probe.jpg"); refresh("map", "/map.jpg"); stats(); }, 250);
</script></body></html>
)HTML";

}  // namespace vbl::live
