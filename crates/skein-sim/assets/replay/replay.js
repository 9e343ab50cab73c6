// skein replay page: animates a run from the data embedded in the page (no network, no
// library). Drawn on two canvases (top view x–y, side view with z up); every length in the
// data is in millimetres, speeds, accelerations and jerks in thousandths (crates/skein-sim/src/replay.rs).
// The page exposes `window.skeinReplay` (seek, what was drawn where, errors) and, with
// `#selftest=T` in its address, checks itself at time T and writes the result into #selftest.
(function () {
  'use strict';
  var errors = [];
  window.addEventListener('error', function (e) { errors.push(String(e.message || e)); });
  var consoleError = console.error;
  console.error = function () {
    errors.push(Array.prototype.map.call(arguments, String).join(' '));
    consoleError.apply(console, arguments);
  };

  var D = JSON.parse(document.getElementById('skein-data').textContent);
  var $ = function (id) { return document.getElementById(id); };
  if (!D || !D.t || D.t.length === 0 || !D.ids || D.ids.length === 0) {
    $('title').textContent = 'skein replay: no samples in this run';
    window.skeinReplay = { ready: true, errors: errors, drawn: [] };
    return;
  }

  var LEADER_AHEAD = 2.0; // s of the leader's recorded flight drawn ahead of it
  var MODE_COLOURS = ['#1f77b4', '#ff7f0e', '#9467bd', '#222222', '#222222'];
  var MODE_NAMES = ['consensus (12)', 'switching', 'goal seeking', 'virtual leader', 'leader (jump)'];
  var N = D.ids.length;
  var T0 = D.t[0], T1 = D.t[D.t.length - 1];
  var state = { t: T0, playing: false, speed: 1, last: null };
  var show = { region: true, fov: false, formation: true, trails: true, plan: true, labels: true };
  var drawn = [];

  // Identity colours for paths (a hue wheel that stays distinct for dozens of agents).
  function idColour(k, alpha) {
    var h = (k * 137.508) % 360;
    return 'hsla(' + h.toFixed(1) + ',65%,42%,' + alpha + ')';
  }

  // ---- data access ------------------------------------------------------------------
  function frameAt(t) {
    var lo = 0, hi = D.t.length - 1;
    if (t <= D.t[0]) return { i: 0, f: 0 };
    if (t >= D.t[hi]) return { i: hi, f: 0 };
    while (hi - lo > 1) {
      var mid = (lo + hi) >> 1;
      if (D.t[mid] <= t) lo = mid; else hi = mid;
    }
    var span = D.t[hi] - D.t[lo];
    return { i: lo, f: span > 0 ? (t - D.t[lo]) / span : 0 };
  }
  function lerp(arr, i, f) {
    if (f === 0 || i + 1 >= arr.length) return arr[i];
    return arr[i] + (arr[i + 1] - arr[i]) * f;
  }
  // State of track k at frame position fr, in SI units.
  function at(k, fr) {
    var tr = D.tracks[k];
    var f = fr.f;
    if (f > 0 && tr.jump[fr.i + 1]) f = 0; // a jump is not flown: no interpolation across it
    return {
      x: lerp(tr.x, fr.i, f) / 1000, y: lerp(tr.y, fr.i, f) / 1000, z: lerp(tr.z, fr.i, f) / 1000,
      v: lerp(tr.v, fr.i, f) / 1000, a: lerp(tr.a, fr.i, f) / 1000, j: lerp(tr.j, fr.i, f) / 1000,
      m: tr.m[fr.i], ox: tr.ox[fr.i] / 1000, oy: tr.oy[fr.i] / 1000
    };
  }
  var leaderK = D.ids.indexOf(0);

  // ---- geometry ----------------------------------------------------------------------
  function extents() {
    var b = { x0: Infinity, x1: -Infinity, y0: Infinity, y1: -Infinity, z0: Infinity, z1: -Infinity };
    function add(x, y, z) {
      if (!isFinite(x) || !isFinite(y)) return;
      b.x0 = Math.min(b.x0, x); b.x1 = Math.max(b.x1, x); b.y0 = Math.min(b.y0, y); b.y1 = Math.max(b.y1, y);
      if (z !== undefined && isFinite(z)) { b.z0 = Math.min(b.z0, z); b.z1 = Math.max(b.z1, z); }
    }
    if (D.world) { add(D.world[0][0], D.world[0][1], D.world[0][2]); add(D.world[1][0], D.world[1][1], D.world[1][2]); }
    D.tracks.forEach(function (tr) {
      for (var i = 0; i < tr.x.length; i += Math.max(1, Math.floor(tr.x.length / 500))) add(tr.x[i] / 1000, tr.y[i] / 1000, tr.z[i] / 1000);
    });
    if (!D.world) D.obstacles.forEach(function (o) { o.poly.forEach(function (p) { add(p[0], p[1]); }); });
    D.targets.forEach(function (p) { add(p[0], p[1], p[2]); });
    if (!isFinite(b.x0)) b = { x0: -1, x1: 1, y0: -1, y1: 1, z0: 0, z1: 1 };
    if (!isFinite(b.z0)) { b.z0 = 0; b.z1 = 1; }
    var pad = 0.3;
    b.x0 -= pad; b.x1 += pad; b.y0 -= pad; b.y1 += pad; b.z0 -= pad; b.z1 += pad;
    return b;
  }
  var B = extents();
  // The side view's horizontal axis: the one along which the flight spans more.
  var sideAxis = (B.x1 - B.x0 >= B.y1 - B.y0) ? 'x' : 'y';
  $('side-caption').textContent = 'side view (' + sideAxis + '–z, z up)';

  function View(canvas, u0, u1, v0, v1) {
    this.c = canvas; this.ctx = canvas.getContext('2d');
    this.u0 = u0; this.u1 = u1; this.v0 = v0; this.v1 = v1;
  }
  View.prototype.resize = function () {
    var r = this.c.getBoundingClientRect();
    var dpr = window.devicePixelRatio || 1;
    this.w = Math.max(50, r.width); this.h = Math.max(50, r.height); this.dpr = dpr;
    this.c.width = Math.round(this.w * dpr); this.c.height = Math.round(this.h * dpr);
    var m = 18;
    this.s = Math.min((this.w - 2 * m) / (this.u1 - this.u0), (this.h - 2 * m) / (this.v1 - this.v0));
    this.ox = (this.w - this.s * (this.u1 - this.u0)) / 2;
    this.oy = (this.h - this.s * (this.v1 - this.v0)) / 2;
  };
  View.prototype.px = function (u) { return this.ox + (u - this.u0) * this.s; };
  View.prototype.py = function (v) { return this.oy + (this.v1 - v) * this.s; };

  var top = new View($('top'), B.x0, B.x1, B.y0, B.y1);
  var side = sideAxis === 'x' ? new View($('side'), B.x0, B.x1, B.z0, B.z1) : new View($('side'), B.y0, B.y1, B.z0, B.z1);
  var fullPaths = null; // the whole flight, drawn once per size

  function poly(ctx, v, pts) {
    ctx.beginPath();
    pts.forEach(function (p, k) { if (k === 0) ctx.moveTo(v.px(p[0]), v.py(p[1])); else ctx.lineTo(v.px(p[0]), v.py(p[1])); });
    ctx.closePath();
  }
  function hull(pts) {
    var p = pts.slice().sort(function (a, b) { return a[0] - b[0] || a[1] - b[1]; });
    if (p.length < 3) return p;
    var cross = function (o, a, b) { return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]); };
    var lower = [], upper = [];
    p.forEach(function (q) { while (lower.length >= 2 && cross(lower[lower.length - 2], lower[lower.length - 1], q) <= 0) lower.pop(); lower.push(q); });
    p.slice().reverse().forEach(function (q) { while (upper.length >= 2 && cross(upper[upper.length - 2], upper[upper.length - 1], q) <= 0) upper.pop(); upper.push(q); });
    return lower.slice(0, -1).concat(upper.slice(0, -1));
  }

  function renderFullPaths() {
    var c = document.createElement('canvas');
    c.width = top.c.width; c.height = top.c.height;
    var ctx = c.getContext('2d');
    ctx.setTransform(top.dpr, 0, 0, top.dpr, 0, 0);
    D.tracks.forEach(function (tr, k) {
      ctx.strokeStyle = D.ids[k] === 0 ? 'rgba(0,0,0,0.18)' : idColour(k, 0.16);
      ctx.lineWidth = 1;
      ctx.beginPath();
      for (var i = 0; i < tr.x.length; i++) {
        var x = top.px(tr.x[i] / 1000), y = top.py(tr.y[i] / 1000);
        if (i === 0 || tr.jump[i]) ctx.moveTo(x, y); else ctx.lineTo(x, y);
      }
      ctx.stroke();
    });
    fullPaths = c;
  }

  // ---- drawing -----------------------------------------------------------------------
  function drawStatic(v, ctx, sideView) {
    ctx.clearRect(0, 0, v.w, v.h);
    if (D.world) {
      var w0 = D.world[0], w1 = D.world[1];
      ctx.setLineDash([4, 3]); ctx.strokeStyle = '#999'; ctx.lineWidth = 1;
      if (!sideView) ctx.strokeRect(v.px(w0[0]), v.py(w1[1]), (w1[0] - w0[0]) * v.s, (w1[1] - w0[1]) * v.s);
      else {
        var a = sideAxis === 'x' ? 0 : 1;
        ctx.strokeRect(v.px(w0[a]), v.py(w1[2]), (w1[a] - w0[a]) * v.s, (w1[2] - w0[2]) * v.s);
      }
      ctx.setLineDash([]);
    }
    ctx.fillStyle = 'rgba(120,120,120,0.55)';
    D.obstacles.forEach(function (o) {
      if (o.points) {
        o.poly.forEach(function (p) {
          var u = sideView ? (sideAxis === 'x' ? p[0] : p[1]) : p[0];
          ctx.fillRect(v.px(u) - 1.5, v.py(sideView ? (o.z[0] + o.z[1]) / 2 : p[1]) - 1.5, 3, 3);
        });
      } else if (!sideView) {
        if (o.poly.length >= 3) { poly(ctx, v, o.poly); ctx.fill(); }
      } else {
        var us = o.poly.map(function (p) { return sideAxis === 'x' ? p[0] : p[1]; });
        var lo = Math.min.apply(null, us), hi = Math.max.apply(null, us);
        if (isFinite(lo) && isFinite(o.z[0])) ctx.fillRect(v.px(lo), v.py(o.z[1]), (hi - lo) * v.s, (o.z[1] - o.z[0]) * v.s);
      }
    });
    // Targets with the team's tolerance.
    ctx.strokeStyle = '#c0392b'; ctx.lineWidth = 1.5;
    D.targets.forEach(function (p, k) {
      var u = sideView ? (sideAxis === 'x' ? p[0] : p[1]) : p[0];
      var x = v.px(u), y = v.py(sideView ? p[2] : p[1]);
      ctx.beginPath(); ctx.moveTo(x - 5, y - 5); ctx.lineTo(x + 5, y + 5); ctx.moveTo(x - 5, y + 5); ctx.lineTo(x + 5, y - 5); ctx.stroke();
      if (!sideView) {
        ctx.beginPath(); ctx.arc(x, y, Math.max(2, D.reach * v.s), 0, 2 * Math.PI); ctx.stroke();
        ctx.fillStyle = '#c0392b'; ctx.fillText('T' + (k + 1), x + 7, y - 7); ctx.fillStyle = 'rgba(120,120,120,0.55)';
      }
    });
  }

  function snapshotAt(t) {
    var s = null;
    for (var k = 0; k < D.snapshots.length; k++) if (D.snapshots[k].t <= t + 1e-9) s = D.snapshots[k];
    return s;
  }

  function draw() {
    var t = state.t, fr = frameAt(t);
    var now = D.tracks.map(function (_, k) { return at(k, fr); });
    // Top view.
    var ctx = top.ctx;
    ctx.setTransform(top.dpr, 0, 0, top.dpr, 0, 0);
    ctx.font = '11px system-ui, sans-serif';
    drawStatic(top, ctx, false);
    if (show.region) {
      var sn = snapshotAt(t);
      if (sn && sn.polygon.length >= 3) {
        poly(ctx, top, sn.polygon);
        ctx.fillStyle = 'rgba(46,139,87,0.18)'; ctx.fill();
        ctx.strokeStyle = 'rgba(46,139,87,0.9)'; ctx.lineWidth = 1.2; ctx.stroke();
      }
    }
    if (show.trails && fullPaths) {
      ctx.save(); ctx.setTransform(1, 0, 0, 1, 0, 0); ctx.drawImage(fullPaths, 0, 0); ctx.restore();
      // The last 10 s, darker.
      var from = frameAt(t - 10).i;
      D.tracks.forEach(function (tr, k) {
        ctx.strokeStyle = D.ids[k] === 0 ? 'rgba(0,0,0,0.6)' : idColour(k, 0.75);
        ctx.lineWidth = 1.3; ctx.beginPath();
        for (var i = from; i <= fr.i; i++) {
          var x = top.px(tr.x[i] / 1000), y = top.py(tr.y[i] / 1000);
          if (i === from || tr.jump[i]) ctx.moveTo(x, y); else ctx.lineTo(x, y);
        }
        ctx.lineTo(top.px(now[k].x), top.py(now[k].y));
        ctx.stroke();
      });
    }
    if (show.plan && leaderK >= 0) {
      var ahead = frameAt(t + LEADER_AHEAD).i, tr = D.tracks[leaderK];
      ctx.setLineDash([5, 4]); ctx.strokeStyle = 'rgba(0,0,0,0.75)'; ctx.lineWidth = 1.5; ctx.beginPath();
      ctx.moveTo(top.px(now[leaderK].x), top.py(now[leaderK].y));
      for (var i = fr.i + 1; i <= ahead; i++) {
        if (tr.jump[i]) break;
        ctx.lineTo(top.px(tr.x[i] / 1000), top.py(tr.y[i] / 1000));
      }
      ctx.stroke(); ctx.setLineDash([]);
    }
    if (show.formation && leaderK >= 0) {
      var L = now[leaderK];
      var slots = [];
      now.forEach(function (s, k) { if (k !== leaderK && s.m === 0) slots.push([L.x + s.ox, L.y + s.oy]); });
      if (slots.length >= 2) {
        var h = hull(slots);
        ctx.setLineDash([3, 3]); ctx.strokeStyle = 'rgba(31,119,180,0.8)'; ctx.lineWidth = 1;
        poly(ctx, top, h); ctx.stroke(); ctx.setLineDash([]);
      }
    }
    if (show.fov && D.fov > 0) {
      ctx.strokeStyle = 'rgba(46,139,87,0.35)'; ctx.lineWidth = 1;
      now.forEach(function (s, k) {
        if (D.ids[k] === 0) return;
        ctx.beginPath(); ctx.arc(top.px(s.x), top.py(s.y), D.fov * top.s, 0, 2 * Math.PI); ctx.stroke();
      });
    }
    drawn = [];
    var rpx = Math.max(3, D.radius * top.s);
    now.forEach(function (s, k) {
      var x = top.px(s.x), y = top.py(s.y), id = D.ids[k];
      ctx.beginPath();
      if (id === 0) { ctx.rect(x - 4, y - 4, 8, 8); } else { ctx.arc(x, y, rpx, 0, 2 * Math.PI); }
      ctx.fillStyle = MODE_COLOURS[s.m] || '#000'; ctx.fill();
      ctx.strokeStyle = '#000a'; ctx.lineWidth = 1; ctx.stroke();
      drawn.push({ id: id, px: x, py: y, x: s.x, y: s.y, z: s.z, mode: s.m, colour: MODE_COLOURS[s.m] });
    });
    if (show.labels && N <= 40) {
      ctx.fillStyle = '#111';
      now.forEach(function (s, k) { ctx.fillText(D.ids[k] === 0 ? 'L' : String(D.ids[k]), top.px(s.x) + rpx + 2, top.py(s.y) - rpx - 1); });
    }
    // Side view.
    var sc = side.ctx;
    sc.setTransform(side.dpr, 0, 0, side.dpr, 0, 0);
    sc.font = '11px system-ui, sans-serif';
    drawStatic(side, sc, true);
    var srpx = Math.max(2.5, D.radius * side.s);
    now.forEach(function (s) {
      sc.beginPath(); sc.arc(side.px(sideAxis === 'x' ? s.x : s.y), side.py(s.z), srpx, 0, 2 * Math.PI);
      sc.fillStyle = MODE_COLOURS[s.m] || '#000'; sc.fill();
    });
    $('clock').textContent = t.toFixed(2) + ' s of ' + T1.toFixed(2) + ' s';
    $('slider').value = String(Math.round(10000 * (t - T0) / Math.max(1e-9, T1 - T0)));
    drawTimeline();
    markEvent(t);
  }

  // ---- timeline and events -------------------------------------------------------------
  var KIND_COLOURS = {
    switch_started: '#ff7f0e', switch_completed: '#2ca02c', goal_seeking_started: '#9467bd',
    team_reached_target: '#c0392b', emergency_stop: '#d62728', leader_braking: '#8c564b', fallback: '#e377c2',
    collision: '#000', obstacle_contact: '#000', limit_violation: '#000'
  };
  function drawTimeline() {
    var c = $('timeline'), r = c.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    if (c.width !== Math.round(r.width * dpr)) { c.width = Math.round(r.width * dpr); c.height = Math.round(r.height * dpr); }
    var ctx = c.getContext('2d');
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, r.width, r.height);
    var span = Math.max(1e-9, T1 - T0);
    D.events.forEach(function (e) {
      var x = (e.t - T0) / span * r.width;
      ctx.fillStyle = KIND_COLOURS[e.kind] || '#888';
      ctx.fillRect(x - 0.5, 4, 1.5, r.height - 8);
    });
    var cx = (state.t - T0) / span * r.width;
    ctx.fillStyle = '#000'; ctx.fillRect(cx - 1, 0, 2, r.height);
  }
  function buildEvents() {
    var ol = $('events');
    D.events.forEach(function (e, k) {
      var li = document.createElement('li');
      li.textContent = e.t.toFixed(2) + ' s · ' + (e.agent === 0 ? 'run' : 'agent ' + e.agent) + ' · ' + e.kind.replace(/_/g, ' ') + (e.text ? ' — ' + e.text : '');
      li.dataset.k = String(k);
      li.addEventListener('click', function () { pause(); seek(e.t); });
      ol.appendChild(li);
    });
    $('event-count').textContent = '(' + D.events.length + ')';
  }
  var marked = null;
  function markEvent(t) {
    var best = -1;
    for (var k = 0; k < D.events.length; k++) { if (D.events[k].t <= t + 1e-9) best = k; else break; }
    var li = best >= 0 ? $('events').children[best] : null;
    if (li === marked) return;
    if (marked) marked.classList.remove('now');
    if (li) li.classList.add('now');
    marked = li;
  }
  function buildLegend() {
    var g = $('legend'), add = function (sw, text) {
      var s = document.createElement('span'); s.className = 'sw'; s.style.background = sw; g.appendChild(s);
      var l = document.createElement('span'); l.textContent = text; g.appendChild(l);
    };
    MODE_NAMES.slice(0, 4).forEach(function (n, k) { add(MODE_COLOURS[k], n); });
    add('rgba(120,120,120,0.55)', 'obstacle');
    add('rgba(46,139,87,0.3)', 'common region / field of view');
    add('#c0392b', 'target (circle: team tolerance ' + D.reach + ' m)');
  }

  // ---- hover -----------------------------------------------------------------------
  function hover(ev) {
    var r = top.c.getBoundingClientRect(), mx = ev.clientX - r.left, my = ev.clientY - r.top, tip = $('tip');
    var best = null, bd = Math.max(8, D.radius * top.s + 3);
    drawn.forEach(function (d) { var dd = Math.hypot(d.px - mx, d.py - my); if (dd < bd) { bd = dd; best = d; } });
    if (!best) { tip.hidden = true; return; }
    var k = D.ids.indexOf(best.id), s = at(k, frameAt(state.t));
    var lim = best.id === 0 ? D.leader_limits : D.limits;
    var row = function (name, val, l, unit) {
      var ratio = l > 0 ? val / l : 0;
      return name + ' ' + val.toFixed(2) + ' / ' + l + ' ' + unit + ' (' + (100 * ratio).toFixed(0) + ' %)';
    };
    tip.textContent = (best.id === 0 ? 'virtual leader' : 'agent ' + best.id) + ' · ' + (D.modes[s.m] || '?') + '\n' +
      row('‖v‖', s.v, lim[0], 'm/s') + '\n' + row('‖a‖', s.a, lim[1], 'm/s²') + '\n' + row('‖j‖', s.j, lim[2], 'm/s³') +
      '\n(' + s.x.toFixed(2) + ', ' + s.y.toFixed(2) + ', ' + s.z.toFixed(2) + ') m';
    tip.hidden = false;
    var vr = $('views').getBoundingClientRect();
    tip.style.left = (ev.clientX - vr.left + 14) + 'px'; tip.style.top = (ev.clientY - vr.top + 10) + 'px';
  }

  // ---- playback ----------------------------------------------------------------------
  function seek(t) { state.t = Math.min(T1, Math.max(T0, t)); draw(); }
  function pause() { state.playing = false; $('play').textContent = '▶ play'; }
  function play() {
    if (state.t >= T1) state.t = T0;
    state.playing = true; state.last = null; $('play').textContent = '❚❚ pause';
    requestAnimationFrame(tick);
  }
  function tick(ms) {
    if (!state.playing) return;
    if (state.last !== null) state.t += (ms - state.last) / 1000 * state.speed;
    state.last = ms;
    if (state.t >= T1) { state.t = T1; pause(); }
    draw();
    if (state.playing) requestAnimationFrame(tick);
  }
  function stepEpoch(dir) {
    var T = D.planner_period > 0 ? D.planner_period : 0.25;
    var k = Math.floor((state.t + 1e-9) / T) + dir;
    pause(); seek(k * T);
  }

  function layout() {
    top.resize(); side.resize(); renderFullPaths(); draw();
  }

  $('title').textContent = 'skein replay — ' + D.name + ' (' + (N - (leaderK >= 0 ? 1 : 0)) + ' vehicles)';
  $('play').addEventListener('click', function () { if (state.playing) pause(); else play(); });
  $('prev').addEventListener('click', function () { stepEpoch(-1); });
  $('next').addEventListener('click', function () { stepEpoch(1); });
  $('speed').addEventListener('change', function (e) { state.speed = parseFloat(e.target.value) || 1; });
  $('slider').addEventListener('input', function (e) { pause(); seek(T0 + (T1 - T0) * parseInt(e.target.value, 10) / 10000); });
  $('timeline').addEventListener('click', function (e) {
    var r = e.target.getBoundingClientRect(); pause(); seek(T0 + (T1 - T0) * (e.clientX - r.left) / r.width);
  });
  ['region', 'fov', 'formation', 'trails', 'plan', 'labels'].forEach(function (name) {
    $('show-' + name).addEventListener('change', function (e) { show[name] = e.target.checked; draw(); });
  });
  top.c.addEventListener('mousemove', hover);
  top.c.addEventListener('mouseleave', function () { $('tip').hidden = true; });
  document.addEventListener('keydown', function (e) {
    if (e.key === ' ') { e.preventDefault(); if (state.playing) pause(); else play(); }
    if (e.key === 'ArrowRight') stepEpoch(1);
    if (e.key === 'ArrowLeft') stepEpoch(-1);
  });
  window.addEventListener('resize', layout);
  buildLegend();
  buildEvents();
  layout();

  // ---- what the page exposes, and its self-test ----------------------------------------
  function hexRgb(h) { return [parseInt(h.slice(1, 3), 16), parseInt(h.slice(3, 5), 16), parseInt(h.slice(5, 7), 16)]; }
  function selfTest(t) {
    show.labels = false; show.fov = false;
    seek(t);
    var ctx = top.ctx, vehicles = [];
    drawn.forEach(function (d) {
      var p = ctx.getImageData(Math.round(d.px * top.dpr), Math.round(d.py * top.dpr), 1, 1).data, want = hexRgb(d.colour);
      var ok = Math.abs(p[0] - want[0]) <= 12 && Math.abs(p[1] - want[1]) <= 12 && Math.abs(p[2] - want[2]) <= 12 && p[3] > 200;
      vehicles.push({ id: d.id, px: d.px, py: d.py, x: d.x, y: d.y, painted: ok, pixel: [p[0], p[1], p[2], p[3]] });
    });
    return {
      t: state.t, errors: errors.slice(), vehicles: vehicles, frames: D.t.length,
      transform: { ox: top.ox, oy: top.oy, s: top.s, u0: top.u0, v1: top.v1, dpr: top.dpr }
    };
  }
  window.skeinReplay = {
    ready: true, errors: errors, seek: seek, selfTest: selfTest,
    get drawn() { return drawn.slice(); }, get t() { return state.t; }
  };
  var m = /selftest=([0-9.eE+-]+)/.exec(location.hash);
  if (m) {
    var out = $('selftest');
    out.textContent = JSON.stringify(selfTest(parseFloat(m[1])));
    out.hidden = false;
  } else {
    var at0 = /[#&]t=([0-9.eE+-]+)/.exec(location.hash);
    if (at0) seek(parseFloat(at0[1]));
  }
})();
