"""The page template of the HTML export: the meshcat viewer bundle, the scene, the
animation and the control bar, filled in by :func:`planner.output.html.render_page`."""

from __future__ import annotations

PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; font: 13px sans-serif; color: #222; background: #f7f7f5; }}
#meshcat-pane {{ width: 100vw; height: calc(100vh - {bar}px); overflow: hidden; }}
#bar {{ position: absolute; left: 0; right: 0; bottom: 0; height: {bar}px;
  box-sizing: border-box; padding: 5px 10px; background: #ffffff;
  border-top: 1px solid #d0d3d8; }}
#row1, #row2 {{ display: flex; align-items: center; gap: 10px; white-space: nowrap; }}
#row2 {{ margin-top: 4px; overflow: hidden; }}
#play {{ width: 34px; height: 24px; font-size: 14px; }}
#track {{ position: relative; flex: 1; height: 24px; }}
#slider {{ position: absolute; left: 0; right: 0; top: 0; width: 100%; margin: 0;
  height: 24px; background: transparent; }}
#settle {{ position: absolute; top: 9px; height: 6px; right: 0; background: #d8dbe0; }}
#tfmark, #activemark {{ position: absolute; top: 3px; width: 2px; height: 18px; }}
#tfmark {{ background: #777; }}
#activemark {{ background: #c62828; }}
#readout {{ font-variant-numeric: tabular-nums; min-width: 16em; }}
#phase.settle {{ color: #777; }}
#active.now {{ color: #c62828; font-weight: bold; }}
#caption {{ color: #444; overflow: hidden; text-overflow: ellipsis; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="bar">
<div id="row1">
<button id="play" title="play / pause (space)">&#10074;&#10074;</button>
<div id="track"><div id="settle" title="settle: the goal is held after T_f"></div>
<div id="tfmark" title="T_f: end of the reference"></div>
<div id="activemark" title="active constraint"></div>
<input id="slider" type="range" min="0" step="0.001" value="0"></div>
<span id="readout">t = <span id="time">0.000</span> s <span id="phase"></span></span>
<select id="speed" title="playback speed"><option value="0.25">0.25&times;</option>
<option value="0.5">0.5&times;</option><option value="1" selected>1&times;</option></select>
</div>
<div id="row2"><span id="active"></span>
<span id="caption">{caption} &middot;
<span style="color:{reference}">&#9473; reference path</span>
<span style="color:{actual}">&#9473; simulated path</span>
&middot; drag to orbit; #t=SECONDS in the address freezes a moment</span></div>
</div>
<script>
{bundle}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var player = {player};
(function () {{
  // meshcat sizes its canvas to the whole window height; fit it to the pane above the bar
  var pane = document.getElementById("meshcat-pane");
  function fitPane() {{ viewer.set_3d_pane_size(pane.offsetWidth, pane.offsetHeight); }}
  fitPane();
  window.addEventListener("resize", fitPane);
  var scene = [
{scene}
  ];
  scene.forEach(function (text) {{
    var raw = atob(text);
    var bytes = new Uint8Array(raw.length);
    for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }});
  viewer.animator.pause();  // the clock below drives the clip
  var $ = function (id) {{ return document.getElementById(id); }};
  var slider = $("slider"), button = $("play");
  var end = player.end, loopEnd = player.loop_end > 0 ? player.loop_end : end;
  slider.max = end;
  var pct = function (t) {{ return (end > 0 ? 100 * t / end : 0) + "%"; }};
  $("settle").style.left = pct(player.t_f);
  $("tfmark").style.left = pct(player.t_f);
  if (player.active_time === null) $("activemark").style.display = "none";
  else $("activemark").style.left = pct(player.active_time);
  $("active").textContent = player.active ? "active constraint: " + player.active : "";
  var t = 0, playing = true, speed = 1, last = null;
  function show(time) {{
    t = Math.max(0, Math.min(end, time));
    viewer.animator.seek(t);
    slider.value = t;
    $("time").textContent = t.toFixed(3);
    var settling = t > player.t_f + 1e-9;
    $("phase").textContent = settling ? "settle (goal held since T_f = " +
      player.t_f.toFixed(3) + " s)" : "motion, T_f = " + player.t_f.toFixed(3) + " s";
    $("phase").className = settling ? "settle" : "";
    var near = player.active_time !== null && Math.abs(t - player.active_time) < 0.05;
    $("active").className = near ? "now" : "";
  }}
  function setPlaying(on) {{
    playing = on;
    button.innerHTML = on ? "&#10074;&#10074;" : "&#9654;";
    last = null;
  }}
  function tick(now) {{
    if (playing) {{
      if (last !== null) {{
        var next = t + speed * (now - last) / 1000;
        show(next > loopEnd ? 0 : next);
      }}
      last = now;
    }}
    requestAnimationFrame(tick);
  }}
  button.addEventListener("click", function () {{ setPlaying(!playing); }});
  slider.addEventListener("input", function () {{
    setPlaying(false);
    show(parseFloat(slider.value));
  }});
  $("speed").addEventListener("change", function () {{ speed = parseFloat(this.value); }});
  document.addEventListener("keydown", function (e) {{
    if (e.code === "Space" && e.target.tagName !== "SELECT") {{
      setPlaying(!playing);
      e.preventDefault();
    }}
  }});
  function freezeAtFragment() {{
    var m = /(?:^#|[#&])t=([0-9.eE+-]+)/.exec(window.location.hash);
    if (m && isFinite(parseFloat(m[1]))) {{
      setPlaying(false);
      show(parseFloat(m[1]));
    }}
  }}
  show(0);
  freezeAtFragment();
  window.addEventListener("hashchange", freezeAtFragment);
  requestAnimationFrame(tick);
}})();
</script>
</body>
</html>
"""
