/* The SPLASH game view: one page for the live shoreside view and the replay of pulled logs.
 * Plain JS and SVG, no build step, nothing loaded from outside this server.
 * The page's own state is window.splashView (the tests read it, and the DOM's data-* attributes). */
(function () {
  'use strict';
  var SVGNS = 'http://www.w3.org/2000/svg';
  var COLOR = { blue: '#1f77b4', red: '#d62728', '': '#777' };
  var LIGHT = { blue: 'rgba(31,119,180,0.13)', red: 'rgba(214,39,40,0.13)' };
  var EARTH_R = 6378137.0;
  var TRAIL_S = 30;            // seconds of trail behind each boat
  var MAX_TRAIL_POINTS = 240;
  var V = window.splashView = { mode: '', t: 0, boats: {}, score: { blue: 0, red: 0 }, events: [], applied: [],
                                seeks: [], seen: {}, firstFrameAt: null };
  var $ = function (id) { return document.getElementById(id); };

  function svg(tag, attrs, parent) {
    var e = document.createElementNS(SVGNS, tag);
    for (var k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function html(tag, attrs, parent, text) {
    var e = document.createElement(tag);
    for (var k in attrs) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }
  function clockText(s, decimals) {
    if (s === null || s === undefined || !isFinite(s)) return '-';
    var neg = s < 0; s = Math.abs(s);
    var m = Math.floor(s / 60), r = s - 60 * m;
    var sec = decimals ? r.toFixed(decimals) : String(Math.floor(r));
    if (r < 10) sec = '0' + sec;
    return (neg ? '-' : '') + m + ':' + sec;
  }
  function lastChange(changes, t, dflt) {   // value of a [[t, v], ...] change list at time t
    var lo = 0, hi = changes.length - 1, best = -1;
    while (lo <= hi) { var mid = (lo + hi) >> 1; if (changes[mid][0] <= t) { best = mid; lo = mid + 1; } else hi = mid - 1; }
    return best < 0 ? dflt : changes[best][1];
  }
  function countUpTo(times, t) { var n = 0; for (var i = 0; i < times.length; i++) if (times[i] <= t) n++; return n; }

  // ---- the map ------------------------------------------------------------------------------
  var map = { P: null, rot: 0, origin: null, boatLen: 4, scene: null };
  var fmt = function (q) { return q[0].toFixed(2) + ',' + q[1].toFixed(2); };

  function drawScene(scene) {
    var m = $('map'); m.innerHTML = '';
    map.scene = scene;
    // north up (MOOS local x east, y north), or the field's own frame (its long side across)
    var aligned = $('orient').value === 'field' && scene.field.frame, A = aligned ? scene.field.frame.affine : null;
    var toView = aligned ? function (x, y) { return [A[0][0] * x + A[0][1] * y + A[0][2], A[1][0] * x + A[1][1] * y + A[1][2]]; }
                         : function (x, y) { return [x, y]; };
    map.rot = aligned ? scene.field.frame.rotation : 0;
    var pts = scene.field.region.concat(scene.field.zones.red, scene.field.zones.blue).map(function (p) { return toView(p[0], p[1]); });
    var xs = pts.map(function (p) { return p[0]; }), ys = pts.map(function (p) { return p[1]; });
    var minx = Math.min.apply(null, xs), maxx = Math.max.apply(null, xs);
    var miny = Math.min.apply(null, ys), maxy = Math.max.apply(null, ys);
    var pad = 0.08 * Math.max(maxx - minx, maxy - miny);
    minx -= pad; maxx += pad; miny -= pad; maxy += pad;
    map.P = function (x, y) { var v = toView(x, y); return [v[0] - minx, maxy - v[1]]; };
    map.inv = function (sx, sy) {   // screen -> MOOS local (the frame is rigid: its inverse is its transpose)
      var u = sx + minx, v = maxy - sy;
      if (!aligned) return [u, v];
      u -= A[0][2]; v -= A[1][2];
      return [A[0][0] * u + A[1][0] * v, A[0][1] * u + A[1][1] * v];
    };
    map.origin = scene.origin;
    map.boatLen = Math.max(3, (maxx - minx) / 45);
    m.setAttribute('viewBox', '0 0 ' + (maxx - minx).toFixed(2) + ' ' + (maxy - miny).toFixed(2));
    m.setAttribute('preserveAspectRatio', 'xMidYMid meet');
    var poly = function (p) { return p.map(function (q) { return fmt(map.P(q[0], q[1])); }).join(' '); };
    ['blue', 'red'].forEach(function (team) {
      svg('polygon', { points: poly(scene.field.zones[team]), fill: LIGHT[team], stroke: 'none', 'class': 'zone', 'data-team': team }, m);
    });
    svg('polygon', { points: poly(scene.field.region), fill: 'none', stroke: '#345', 'stroke-width': map.boatLen / 8, id: 'boundary' }, m);
    var fr = scene.field.flag_range || 10;
    ['blue', 'red'].forEach(function (team) {
      var f = scene.field.flags[team], fp = map.P(f[0], f[1]), fx = fp[0], fy = fp[1];
      svg('circle', { cx: fx, cy: fy, r: fr, fill: 'none', stroke: COLOR[team], 'stroke-dasharray': '1.5 1.5', 'stroke-width': 0.4 }, m);
      var g = svg('g', { id: 'flag-' + team, 'class': 'flag', 'data-x': f[0], 'data-y': f[1] }, m);
      var L = map.boatLen;
      svg('line', { x1: fx, y1: fy, x2: fx, y2: fy - 1.6 * L, stroke: '#333', 'stroke-width': L / 10 }, g);
      svg('polygon', { points: fx + ',' + (fy - 1.6 * L) + ' ' + (fx + 1.1 * L) + ',' + (fy - 1.3 * L) + ' ' + fx + ',' + (fy - L),
                       fill: COLOR[team] }, g);
    });
    svg('g', { id: 'trails' }, m);
    svg('g', { id: 'boats-layer' }, m);
    m.addEventListener('mousemove', function (ev) {
      var p = m.createSVGPoint(); p.x = ev.clientX; p.y = ev.clientY;
      var q = p.matrixTransform(m.getScreenCTM().inverse()), w = map.inv(q.x, q.y);
      $('cursor').textContent = coordText(w[0], w[1]);
    });
  }

  function coordText(x, y) {
    if ($('coords').value === 'latlon' && map.origin) {
      var lat0 = map.origin[0], lon0 = map.origin[1];
      var lat = lat0 + (y / EARTH_R) * 180 / Math.PI;
      var lon = lon0 + (x / (EARTH_R * Math.cos(lat0 * Math.PI / 180))) * 180 / Math.PI;
      return lat.toFixed(6) + ', ' + lon.toFixed(6);
    }
    if ($('coords').value === 'latlon') return 'no LatOrigin: ' + x.toFixed(1) + ', ' + y.toFixed(1) + ' m';
    return 'x ' + x.toFixed(1) + '  y ' + y.toFixed(1) + ' m';
  }

  function boatShape(role, team) {
    var layer = $('boats-layer'), L = map.boatLen;
    var g = svg('g', { id: 'boat-' + role, 'class': 'boat', 'data-role': role, 'data-team': team }, layer);
    var hull = svg('g', { 'class': 'hull' }, g);
    svg('circle', { 'class': 'tag-ring', r: 0.9 * L, fill: 'none', stroke: '#000', 'stroke-width': L / 8,
                    'stroke-dasharray': (L / 3) + ' ' + (L / 5), visibility: 'hidden' }, hull);
    svg('polygon', { 'class': 'body', points: '0,' + (-L / 2) + ' ' + (L / 3) + ',' + (L / 2) + ' ' + (-L / 3) + ',' + (L / 2),
                     fill: COLOR[team] || COLOR[''], stroke: '#111', 'stroke-width': L / 20 }, hull);
    svg('circle', { 'class': 'carried-flag', r: L / 3.2, cx: 0, cy: L / 6, fill: COLOR[team === 'blue' ? 'red' : 'blue'],
                    stroke: '#fff', 'stroke-width': L / 16, visibility: 'hidden' }, hull);
    var label = svg('text', { 'class': 'label', 'font-size': 0.8 * L, x: 0.8 * L, y: -0.6 * L, fill: '#111' }, g);
    label.textContent = role;
    svg('title', {}, g);
    svg('polyline', { id: 'trail-' + role, 'class': 'trail', fill: 'none', stroke: COLOR[team] || COLOR[''],
                      'stroke-width': L / 8, 'stroke-opacity': 0.55, points: '' }, $('trails'));
    return g;
  }

  function drawBoat(role, s) {   // s: {team, x, y, h, tagged, has_flag, option, speed}
    var g = $('boat-' + role) || boatShape(role, s.team || '');
    V.boats[role] = s;
    if (s.x === null || s.x === undefined || s.y === null) { g.setAttribute('visibility', 'hidden'); return; }
    g.setAttribute('visibility', 'visible');
    var q = map.P(s.x, s.y), X = q[0], Y = q[1], h = s.h || 0;
    g.firstChild.setAttribute('transform', 'translate(' + X.toFixed(2) + ',' + Y.toFixed(2) + ') rotate(' + (h - map.rot).toFixed(1) + ')');
    var label = g.querySelector('.label');
    label.setAttribute('x', (X + 0.8 * map.boatLen).toFixed(2)); label.setAttribute('y', (Y - 0.6 * map.boatLen).toFixed(2));
    g.querySelector('.tag-ring').setAttribute('visibility', s.tagged ? 'visible' : 'hidden');
    g.querySelector('.carried-flag').setAttribute('visibility', s.has_flag ? 'visible' : 'hidden');
    g.querySelector('.body').setAttribute('fill-opacity', s.tagged ? 0.35 : 1);
    g.setAttribute('data-x', s.x); g.setAttribute('data-y', s.y); g.setAttribute('data-h', h);
    if (s.t !== undefined) g.setAttribute('data-t', s.t);
    g.setAttribute('data-tagged', s.tagged ? 'true' : 'false'); g.setAttribute('data-flag', s.has_flag ? 'true' : 'false');
    g.querySelector('title').textContent = role + ': ' + coordText(s.x, s.y) + ', heading ' + h.toFixed(0) +
      (s.speed !== undefined && s.speed !== null ? ', ' + s.speed.toFixed(2) + ' m/s' : '');
  }

  function drawTrail(role, points) {   // points: [[x, y], ...]
    var line = $('trail-' + role);
    if (!line) return;
    var step = Math.max(1, Math.ceil(points.length / MAX_TRAIL_POINTS)), out = [];
    for (var i = 0; i < points.length; i += step) if (points[i][0] !== null) out.push(fmt(map.P(points[i][0], points[i][1])));
    var last = points[points.length - 1];
    if (last && last[0] !== null && (points.length - 1) % step) out.push(fmt(map.P(last[0], last[1])));
    line.setAttribute('points', out.join(' '));
  }

  function setScore(score) {
    V.score = { blue: score.blue, red: score.red };
    $('score-blue').textContent = score.blue; $('score-red').textContent = score.red;
  }

  // ---- boats table --------------------------------------------------------------------------
  var NUMBER = { one: 1, two: 2, three: 3, four: 4, five: 5, six: 6, seven: 7, eight: 8, nine: 9, ten: 10 };
  function slotKey(role) {   // the simulator's slot order: blue first, then by role number
    var team = role.indexOf('blue') >= 0 ? 0 : role.indexOf('red') >= 0 ? 1 : 2, last = role.split('_').pop();
    return team * 1000 + (NUMBER[last] || parseInt(last, 10) || 999);
  }
  function boatRow(role, team) {
    var row = $('row-' + role);
    if (row) return row;
    var body = document.querySelector('#boats tbody'), key = slotKey;
    row = html('tr', { id: 'row-' + role }, null);
    var after = Array.prototype.find.call(body.children, function (tr) { return key(tr.id.slice(4)) > key(role); });
    body.insertBefore(row, after || null);
    var c0 = html('td', {}, row); html('span', { 'class': 'swatch', style: 'background:' + (COLOR[team] || COLOR['']) }, c0);
    html('td', { 'class': 'role' }, row, role);
    html('td', { 'class': 'option' }, row, '');
    html('td', { 'class': 'state' }, row, '');
    html('td', { 'class': 'health' }, row, '');
    var c5 = html('td', { 'class': 'perboat' }, row);
    if (V.control) {
      [['deploy', 'D', 'DEPLOY'], ['return', 'R', 'RETURN'], ['stop', 'S', 'STOP']].forEach(function (b) {
        var btn = html('button', { type: 'button', 'class': 'ctl mini ' + b[0], 'data-action': b[0], 'data-target': role,
                                   title: b[2] + ' ' + role }, c5, b[1]);
        btn.addEventListener('click', pressed);
      });
    }
    return row;
  }
  function setRow(role, s) {
    var row = boatRow(role, s.team || '');
    row.querySelector('.option').textContent = s.option || '';
    var st = [];
    if (s.tagged) st.push('TAGGED');
    if (s.has_flag) st.push('HAS FLAG');
    row.querySelector('.state').textContent = st.join(', ') || '-';
    row.querySelector('.state').className = 'state' + (s.tagged ? ' warn' : '');
  }
  function setHealth(role, h) {
    var row = boatRow(role, (V.boats[role] || {}).team || ''), cell = row.querySelector('.health');
    cell.innerHTML = '';
    var parts = [];
    if (h.state) parts.push(h.state);
    if (h.report_age !== null && h.report_age !== undefined) parts.push('report ' + h.report_age.toFixed(1) + ' s');
    if (h.heartbeat_age !== null && h.heartbeat_age !== undefined) parts.push('beat ' + h.heartbeat_age.toFixed(1) + ' s');
    if (h.infer_ms) parts.push(h.infer_ms + ' ms');
    html('div', { 'class': h.stale && h.stale.length ? '' : 'ok' }, cell, parts.join(', ') || '-');
    if (h.stale && h.stale.length) html('div', { 'class': 'warn' }, cell, h.stale.join('; '));
    var ages = h.ages || {}, keys = Object.keys(ages).sort();
    var worst = function (prefix) {   // the oldest of the policy's required inputs of one kind
      var best = null;
      keys.forEach(function (k) { if (k.indexOf(prefix) === 0) { var v = ages[k] === 'never' ? Infinity : parseFloat(ages[k]); if (best === null || v > best[1]) best = [k, v]; } });
      return best;
    };
    var nav = worst('NAV_'), rep = worst('NODE_REPORT_');
    if (keys.length) html('div', { 'class': 'small ages', title: 'age (MOOS s) of every input, as POLICY_STATUS says:\n' +
                                   keys.map(function (k) { return k + ' ' + ages[k]; }).join('\n') }, cell,
                          'inputs: ' + [nav, rep].filter(Boolean).map(function (w) { return w[0] + ' ' + (isFinite(w[1]) ? w[1].toFixed(2) + ' s' : 'never'); }).join(', '));
    row.setAttribute('data-stale', h.stale && h.stale.length ? 'true' : 'false');
  }

  // ---- events -------------------------------------------------------------------------------
  function setEvents(events, origin) {
    V.events = events;
    var list = $('events'); list.innerHTML = '';
    events.forEach(function (e, i) {
      var li = html('li', { 'data-time': e.time, 'data-kind': e.kind, 'data-role': e.role, 'data-index': i }, list);
      html('span', { 'class': 'et' }, li, clockText(e.time - origin, 1));
      html('span', { 'class': 'kind ' + e.kind }, li, e.kind.replace('_', ' '));
      html('span', {}, li, e.detail);
      li.title = e.where || '';
    });
    $('event-count').textContent = '(' + events.length + ')';
  }
  function markEvents(t) {
    var items = $('events').children, current = -1;
    for (var i = 0; i < items.length; i++) {
      var et = parseFloat(items[i].getAttribute('data-time'));
      items[i].classList.toggle('future', et > t + 1e-6);
      if (et <= t + 1e-6) current = i;
      items[i].classList.remove('current');
    }
    if (current >= 0) items[current].classList.add('current');
    if (current !== V.currentEvent) {   // keep the latest event in sight while playing or seeking
      V.currentEvent = current;
      var item = items[Math.max(current, 0)], list = $('events');
      if (item) list.scrollTop = Math.max(0, item.offsetTop - list.offsetTop - list.clientHeight / 2);
    }
  }

  // ---- reward curve -------------------------------------------------------------------------
  var chart = { t0: 0, t1: 1, lo: -1, hi: 1 };
  function drawReward(series, t0, t1, captures) {   // series: {team: [[t, v], ...]}
    var r = $('reward'), W = r.clientWidth || 600, H = r.clientHeight || 130, pad = 28;
    r.setAttribute('viewBox', '0 0 ' + W + ' ' + H); r.innerHTML = '';
    var lo = Infinity, hi = -Infinity;
    Object.keys(series).forEach(function (team) { series[team].forEach(function (p) { if (p[1] !== null) { lo = Math.min(lo, p[1]); hi = Math.max(hi, p[1]); } }); });
    var empty = !isFinite(lo);
    if (empty) { lo = -1; hi = 1; }
    if (hi - lo < 1e-9) { lo -= 0.5; hi += 0.5; }
    chart = { t0: t0, t1: Math.max(t1, t0 + 1e-3), lo: lo, hi: hi, W: W, H: H, pad: pad };
    var X = chartX, Y = function (v) { return H - 14 - (v - lo) / (hi - lo) * (H - 24); };
    svg('line', { x1: pad, y1: H - 14, x2: W - 4, y2: H - 14, stroke: '#999' }, r);
    var lbl = function (x, y, text, anchor) { var e = svg('text', { x: x, y: y, 'font-size': 10, fill: '#666', 'text-anchor': anchor || 'start' }, r); e.textContent = text; };
    lbl(2, Y(hi) + 8, hi.toFixed(2)); lbl(2, Y(lo), lo.toFixed(2));
    lbl(pad, H - 2, clockText(t0 - V.clockOrigin)); lbl(W - 4, H - 2, clockText(t1 - V.clockOrigin), 'end');
    (captures || []).forEach(function (c) {
      svg('line', { x1: X(c[0]), x2: X(c[0]), y1: 4, y2: H - 14, stroke: COLOR[c[1]], 'stroke-dasharray': '3 3', 'class': 'capture-mark' }, r);
    });
    Object.keys(series).forEach(function (team) {
      var pts = series[team], step = Math.max(1, Math.ceil(pts.length / (2 * W))), out = [];
      for (var i = 0; i < pts.length; i += step) if (pts[i][1] !== null) out.push(X(pts[i][0]).toFixed(1) + ',' + Y(pts[i][1]).toFixed(1));
      svg('polyline', { points: out.join(' '), fill: 'none', stroke: COLOR[team], 'stroke-width': 1.5, 'class': 'reward-' + team }, r);
    });
    if (empty) lbl(W / 2, H / 2, V.mode === 'live' ? 'no SPLASH_REWARD yet (the policies post it with reward = FILE)' : 'no reward curve: give --reward FILE', 'middle');
    svg('line', { id: 'reward-cursor', x1: X(V.t), x2: X(V.t), y1: 2, y2: H - 14, stroke: '#111', 'stroke-width': 1.2 }, r);
  }
  function chartX(t) { return chart.pad + (t - chart.t0) / (chart.t1 - chart.t0) * (chart.W - chart.pad - 4); }
  function moveCursor(t) {
    var c = $('reward-cursor');
    if (c) { var x = chartX(t).toFixed(1); c.setAttribute('x1', x); c.setAttribute('x2', x); c.setAttribute('data-t', t); }
  }

  // ---- replay -------------------------------------------------------------------------------
  function startReplay(b) {
    V.mode = 'replay'; V.bundle = b; V.clockOrigin = b.start; V.t = b.start;
    $('link').textContent = 'replay'; $('link').className = 'badge replay';
    $('title').textContent = 'replay ' + b.mission_hash;
    var notes = (b.missing || []).map(function (m) { return 'missing: ' + m; });
    if (notes.length) banner(notes.join('\n'), false);
    drawScene(b);
    Object.keys(b.tracks).forEach(function (role) { var team = b.roles[role] ? b.roles[role].team : ''; boatShape(role, team); boatRow(role, team); });
    setEvents(b.events, b.start);
    $('events').classList.add('seekable');
    $('events').addEventListener('click', function (ev) {
      var li = ev.target.closest('li'); if (li) { seek(parseFloat(li.getAttribute('data-time'))); }
    });
    $('transport').hidden = false;
    var s = $('slider'); s.min = b.start; s.max = b.end; s.step = 0.1; s.value = b.start;
    s.addEventListener('input', function () { pause(); seek(parseFloat(s.value)); });
    $('play').addEventListener('click', function () { if (V.playing) pause(); else play(); });
    document.addEventListener('keydown', function (ev) {
      if (ev.target.tagName === 'INPUT' && ev.target.type !== 'range') return;
      if (ev.key === ' ') { ev.preventDefault(); if (V.playing) pause(); else play(); }
      else if (ev.key === 'ArrowRight') seek(V.t + 5); else if (ev.key === 'ArrowLeft') seek(V.t - 5);
    });
    var series = {}, caps = [];
    if (b.reward) Object.keys(b.reward.teams).forEach(function (team) {
      series[team] = b.reward.time.map(function (t, i) { return [t, b.reward.teams[team][i]]; });
    });
    ['blue', 'red'].forEach(function (team) { b.captures[team].forEach(function (t) { caps.push([t, team]); }); });
    if (b.reward) $('reward-caption').textContent = 'learned reward per team (' + b.reward.path + ', sha256 ' + b.reward.sha256.slice(0, 12) + '); dashed: captures; click to seek';
    var redraw = function () { drawReward(series, b.start, b.end, caps); moveCursor(V.t); };
    redraw(); window.addEventListener('resize', redraw);
    $('reward').addEventListener('click', function (ev) {
      var box = $('reward').getBoundingClientRect(), x = (ev.clientX - box.left) * chart.W / box.width;
      seek(chart.t0 + (x - chart.pad) / (chart.W - chart.pad - 4) * (chart.t1 - chart.t0));
    });
    render(b.start);
    requestAnimationFrame(function () { V.firstFrameAt = performance.timeOrigin + performance.now(); });
  }

  function stateAt(role, t) {
    var b = V.bundle, tr = b.tracks[role], g = b.grid;
    var fi = (t - g.t0) * g.rate, i = Math.max(0, Math.min(g.n - 1, Math.floor(fi))), j = Math.min(g.n - 1, i + 1);
    var f = Math.max(0, Math.min(1, fi - i));
    var pick = function (a) {
      var u = a[i], v = a[j];
      if (u === null || u === undefined) return v === undefined ? null : (f >= 0.5 ? v : null);
      if (v === null || v === undefined) return u;
      return u + (v - u) * f;
    };
    var h0 = tr.h[i], h1 = tr.h[j], h = h0;
    if (h0 !== null && h1 !== null) { var d = ((h1 - h0 + 540) % 360) - 180; h = (h0 + d * f + 360) % 360; }
    return { team: b.roles[role] ? b.roles[role].team : '', x: pick(tr.x), y: pick(tr.y), h: h, speed: pick(tr.speed),
             tagged: lastChange(tr.tagged, t, false), has_flag: lastChange(tr.has_flag, t, false),
             option: lastChange(tr.option, t, ''), policy: lastChange(tr.policy || [], t, ''), index: i };
  }

  function render(t) {
    var b = V.bundle;
    t = Math.max(b.start, Math.min(b.end, t));
    V.t = t;
    Object.keys(b.tracks).forEach(function (role) {
      var s = stateAt(role, t);
      drawBoat(role, s); setRow(role, s);
      if (b.tracks[role].policy && b.tracks[role].policy.length)
        setHealth(role, { state: s.policy, stale: s.policy && s.policy !== 'acting' ? ['policy ' + s.policy] : [] });
      var tr = b.tracks[role], lo = Math.max(0, s.index - Math.round(TRAIL_S * b.grid.rate)), pts = [];
      for (var k = lo; k <= s.index; k++) pts.push([tr.x[k], tr.y[k]]);
      if (s.x !== null) pts.push([s.x, s.y]);
      drawTrail(role, pts);
    });
    setScore({ blue: countUpTo(b.captures.blue, t), red: countUpTo(b.captures.red, t) });
    $('clock').textContent = clockText(t - b.start, 1);
    $('time').textContent = clockText(t - b.start) + ' / ' + clockText(b.end - b.start);
    if (document.activeElement !== $('slider') || !V.dragging) $('slider').value = t;
    moveCursor(t); markEvents(t);
  }

  function seek(t) {
    var t0 = performance.now();
    render(t);
    V.seeks.push(performance.now() - t0);
    if (V.seeks.length > 1000) V.seeks.shift();
  }
  V.seek = seek;

  function play() {
    if (V.t >= V.bundle.end - 1e-6) render(V.bundle.start);
    V.playing = true; $('play').innerHTML = '&#10074;&#10074;';
    var last = performance.now();
    var step = function (now) {
      if (!V.playing) return;
      var speed = parseFloat($('speed').value) || 1;
      render(V.t + (now - last) / 1000 * speed); last = now;
      if (V.t >= V.bundle.end - 1e-6) { pause(); return; }
      requestAnimationFrame(step);
    };
    requestAnimationFrame(step);
  }
  function pause() { V.playing = false; $('play').innerHTML = '&#9654;'; }
  V.play = play; V.pause = pause;

  // ---- live ---------------------------------------------------------------------------------
  var live = V.live = { trails: {}, rewards: { blue: [], red: [] }, tickWall: 0, clock: null, warp: 1, now: 0, pending: false };

  function startLive(meta) {
    V.mode = 'live';
    $('title').textContent = meta.title;
    if (V.control) {
      $('controls').hidden = false;
      var name = $('operator'); name.value = localStorage.getItem('splash-operator') || '';
      name.addEventListener('change', function () { localStorage.setItem('splash-operator', name.value); });
      document.querySelectorAll('#controls button.ctl').forEach(function (b) { b.addEventListener('click', pressed); });
    } else {
      document.querySelectorAll('.perboat').forEach(function (c) { c.hidden = true; });
    }
    var es = new EventSource('/api/stream');
    V.source = es;
    es.addEventListener('snapshot', function (ev) { liveSnapshot(JSON.parse(ev.data)); });
    es.addEventListener('boat', function (ev) { liveBoat(JSON.parse(ev.data)); });
    es.addEventListener('events', function (ev) { liveEvents(JSON.parse(ev.data)); });
    es.addEventListener('option', function (ev) { var d = JSON.parse(ev.data); var s = V.boats[d.role]; if (s) { s.option = d.option; setRow(d.role, s); } });
    es.addEventListener('reward', function (ev) { var d = JSON.parse(ev.data); live.rewards[d.team].push([d.t, d.v]); scheduleReward(); });
    es.addEventListener('tick', function (ev) { liveTick(JSON.parse(ev.data)); });
    es.addEventListener('link', function (ev) { setLink(JSON.parse(ev.data)); });
    es.onerror = function () { setLink({ state: 'down', message: 'the view server does not answer; reconnecting' }); };
    setInterval(liveClock, 100);
  }

  function liveSnapshot(s) {
    V.snapshot = s; V.boats = {}; V.clockOrigin = 0; live.warp = s.warp || 1;
    drawScene(s);
    document.querySelector('#boats tbody').innerHTML = '';
    live.trails = {};
    Object.keys(s.trails).forEach(function (role) { live.trails[role] = s.trails[role].slice(); });
    Object.keys(s.boats).forEach(function (role) { liveBoat(s.boats[role], true); });
    live.rewards = { blue: s.rewards.blue.slice(), red: s.rewards.red.slice() };
    liveEvents(s); liveTick(s);
    V.warnings = (s.warnings || []).join('\n');
    setLink(s.link);
    requestAnimationFrame(function () { V.firstFrameAt = performance.timeOrigin + performance.now(); });
  }

  function liveBoat(d, quiet) {
    var prev = V.boats[d.role] || {};
    var s = { team: d.team, x: d.x, y: d.y, h: d.h, speed: d.speed, mode: d.mode, t: d.t,
              tagged: d.tagged, has_flag: d.has_flag, option: d.option || prev.option || '' };
    drawBoat(d.role, s); setRow(d.role, s);
    if (d.t !== undefined) {
      var tr = live.trails[d.role] = live.trails[d.role] || [];
      if (!quiet) tr.push([d.t, d.x, d.y]);
      while (tr.length && tr[0][0] < d.t - TRAIL_S * live.warp) tr.shift();
      drawTrail(d.role, tr.map(function (p) { return [p[1], p[2]]; }));
      live.now = Math.max(live.now, d.t);
    }
    if (!quiet) {
      var rec = [d.role, d.x, d.y, d.t];
      requestAnimationFrame(function () { rec.push(performance.timeOrigin + performance.now()); V.applied.push(rec); if (V.applied.length > 5000) V.applied.shift(); });
    }
  }

  function liveEvents(d) {
    Object.keys(V.boats).forEach(function (role) {
      var s = V.boats[role];
      if (role in d.tagged) s.tagged = d.tagged[role];
      if (role in d.has_flag) s.has_flag = d.has_flag[role];
      drawBoat(role, s); setRow(role, s);
    });
    var origin = live.clock && live.clock.deploy_t !== null ? live.clock.deploy_t : 0;
    setEvents(d.events, origin); setScore(d.score);
    var fresh = d.events.map(function (e) { return e.time + '|' + e.kind + '|' + e.role; }).filter(function (k) { return !(k in V.seen); });
    requestAnimationFrame(function () { var now = performance.timeOrigin + performance.now(); fresh.forEach(function (k) { if (!(k in V.seen)) V.seen[k] = now; }); });
    var list = $('events'); list.scrollTop = list.scrollHeight;
    scheduleReward();
  }

  function liveTick(d) {
    V.origin = d.origin; live.clock = d.clock; live.tickWall = performance.now(); live.now = Math.max(live.now, d.now);
    V.clock = d.clock; V.health = d.health; V.link = d.link;
    setLink(d.link);
    Object.keys(d.health).forEach(function (role) { setHealth(role, d.health[role]); });
    var gs = [];
    if (d.clock.mission_hash) gs.push(d.clock.mission_hash);
    gs.push(d.clock.deployed ? 'DEPLOYED' : (d.clock.deploy_t !== null ? 'stopped' : 'not deployed'));
    if (d.clock.game) gs.push('game ' + d.clock.game);
    if (d.bad_mail) gs.push(d.bad_mail + ' unreadable messages');
    $('gamestate').textContent = gs.join(' | ');
    scheduleReward();
  }

  function liveClock() {
    var c = live.clock;
    if (!c) return;
    var played = c.played + (c.deployed ? (performance.now() - live.tickWall) / 1000 * live.warp : 0);
    $('clock').textContent = clockText(played, 1);
  }

  function scheduleReward() {
    if (live.pending) return;
    live.pending = true;
    setTimeout(function () {
      live.pending = false;
      var t1 = Math.max(live.now, 1), t0 = live.clock && live.clock.deploy_t !== null ? live.clock.deploy_t : 0;
      if (t1 - t0 < 10) t1 = t0 + 10;
      V.clockOrigin = t0; V.t = live.now;
      var caps = V.events.filter(function (e) { return e.kind === 'capture'; }).map(function (e) { return [e.time, e.team]; });
      drawReward(live.rewards, t0, t1, caps);
    }, 250);
  }

  function setLink(l) {
    var b = $('link'); b.textContent = l.state; b.className = 'badge ' + l.state; b.title = l.message;
    if (l.state === 'connected') banner(V.warnings || '', false); else banner(l.message, true);
  }

  // ---- operator's buttons -------------------------------------------------------------------
  function pressed(ev) {
    var btn = ev.currentTarget, action = btn.getAttribute('data-action'), target = btn.getAttribute('data-target');
    var out = $('control-result');
    out.textContent = action.toUpperCase() + ' ' + target + '...';
    fetch('/api/control', { method: 'POST', headers: { 'Content-Type': 'application/json', 'X-Splash-View': '1' },
                            body: JSON.stringify({ action: action, target: target, operator: $('operator').value }) })
      .then(function (r) { return r.json().then(function (j) { return [r.ok, j]; }); })
      .then(function (res) {
        out.className = res[0] ? 'ok' : 'warn';
        out.textContent = res[0] ? action.toUpperCase() + ' ' + target + ': posted ' + res[1].posted.map(function (p) { return p[0] + '=' + p[1] + (p[2] ? '' : ' (unconfirmed)'); }).join(', ')
                                 : action.toUpperCase() + ' ' + target + ' refused: ' + res[1].error;
        V.lastControl = res;
      })
      .catch(function (e) { out.className = 'warn'; out.textContent = 'no answer from the view server: ' + e; });
  }

  function banner(text, bad) {
    var b = $('banner');
    b.hidden = !text; b.textContent = text; b.className = bad ? 'bad' : '';
  }

  $('coords').addEventListener('change', function () {
    Object.keys(V.boats).forEach(function (role) { drawBoat(role, V.boats[role]); });
  });
  $('orient').addEventListener('change', function () {   // redraw the field and everything on it
    if (!map.scene) return;
    drawScene(map.scene);
    var roles = V.mode === 'replay' ? Object.keys(V.bundle.tracks) : Object.keys(V.boats);
    roles.forEach(function (role) { boatShape(role, (V.boats[role] || {}).team || (map.scene.roles[role] || {}).team || ''); });
    if (V.mode === 'replay') render(V.t);
    else roles.forEach(function (role) {
      drawBoat(role, V.boats[role]);
      drawTrail(role, (live.trails[role] || []).map(function (p) { return [p[1], p[2]]; }));
    });
  });

  fetch('/api/meta').then(function (r) { return r.json(); }).then(function (meta) {
    V.control = !!meta.control;
    if (!V.control) { var c = $('controls'); c.parentNode.removeChild(c); }
    if (meta.mode === 'replay') {
      return fetch('/api/replay').then(function (r) { return r.json(); }).then(startReplay);
    }
    startLive(meta);
  }).catch(function (e) { banner('cannot load the view: ' + e, true); });
})();
