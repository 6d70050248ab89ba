/* gbnn-mission's map helpers over Leaflet (shipped in gbnn_mission/static/leaflet, never a CDN):
 * the basemap (OpenStreetMap's tiles unless the page names others), the layer styles, tooltips,
 * the legend, and the plan's layers. The plan page (`plan --html`) inlines this file; the
 * service's live page loads it from /static/gbnnmap.js. Offline the tiles fail to load and the
 * map stays grey: every layer is drawn from the page's own data, never from the tiles.
 *
 * OpenStreetMap serves tiles only to pages that send a Referer; a page opened from a file sends
 * none, so a plan page double-clicked from a folder gets no OSM tiles even online. Served over
 * http://127.0.0.1 (`gbnn-mission view FILE.html`, the live page) it sends its origin. A
 * file:// page over OSM's tiles (or whose tiles all fail) shows a notice on the map saying so and
 * how to open it; any other failure (offline, a tile server down) only adds a note to the
 * attribution line.
 *
 * A fleet plan's data carries ``vehicles``: each vehicle's area, track, waypoints and launch
 * point are drawn in its own colour (fleet/report.py's VEHICLE_COLOURS, the PNG's), one legend
 * row and one layer-control entry per vehicle.
 */
"use strict";
window.GbnnMap = (function () {
  // the only thing fetched from outside the page (https://operations.osmfoundation.org/policies/tiles/)
  const TILE_URL = "https://tile.openstreetmap.org/{z}/{x}/{y}.png";
  const ATTRIBUTION = '&copy; <a href="https://www.openstreetmap.org/copyright">OpenStreetMap</a> contributors';
  // the page's origin as Referer to the tile server (the pages' <meta name="referrer"> says the same)
  const REFERRER_POLICY = "strict-origin-when-cross-origin";

  /**
   * The page's tile source: the JSON in its <script type="application/json" id="gbnn-tiles">
   * ({url, attribution, osm}, written by gbnn_mission/report/tiles.py), else OSM's tiles.
   */
  function pageTiles() {
    const el = document.getElementById("gbnn-tiles");
    let t = null;
    try {
      t = el ? JSON.parse(el.textContent) : null;
    } catch (err) {
      t = null;  // a hand-edited page: fall back to OSM rather than draw no map at all
    }
    const url = t && typeof t.url === "string" && t.url ? t.url : TILE_URL;
    return {url, attribution: t && typeof t.attribution === "string" ? t.attribution : ATTRIBUTION,
            osm: url === TILE_URL || !!(t && t.osm)};
  }

  // className: what the browser tests count (path.gbnn-survey, ...)
  const STYLE = {
    survey:   {className: "gbnn-survey", color: "#1f5fa8", weight: 2, fillColor: "#9ccbf5", fillOpacity: 0.3},
    island:   {className: "gbnn-island", color: "#7a5b20", weight: 1, fillColor: "#d9c9a3", fillOpacity: 0.85},
    grown:    {className: "gbnn-grown", color: "#c62828", weight: 1, dashArray: "4 3", fillColor: "#e45756", fillOpacity: 0.3},
    raw:      {className: "gbnn-raw", color: "#7f0000", weight: 1.5, fillColor: "#b71c1c", fillOpacity: 0.75},
    track:    {className: "gbnn-track", color: "#202020", weight: 1.5, opacity: 0.9},
    waypoint: {className: "gbnn-waypoint", radius: 2.5, color: "#136313", weight: 1, fillColor: "#2ca02c", fillOpacity: 1},
    launch:   {className: "gbnn-launch", radius: 7, color: "#000", weight: 2, fillColor: "#ffd400", fillOpacity: 1},
    covered:  {className: "gbnn-covered", color: "#2e7d32", weight: 0, fillColor: "#66bb6a", fillOpacity: 0.55},
    remainder: {className: "gbnn-remainder", color: "#1565c0", weight: 2, dashArray: "6 4"},
    unswept:  {className: "gbnn-unswept", color: "#ff00cc", weight: 2, fillColor: "#ff00cc", fillOpacity: 0.9},
    sailed:   {className: "gbnn-sailed", color: "#000", weight: 1.5},
    vehicle:  {className: "gbnn-vehicle", color: "#000", fillColor: "#ff6f00"},
    // a fleet vehicle's layers: the colour is the vehicle's (vehicleStyle)
    vehicleArea:     {className: "gbnn-vehicle-area", weight: 1, opacity: 0.8, fillOpacity: 0.22},
    vehicleTrack:    {className: "gbnn-vehicle-track", weight: 1.5, opacity: 0.95},
    vehicleWaypoint: {className: "gbnn-vehicle-waypoint", radius: 2.5, color: "#222", weight: 0.75, fillOpacity: 1},
    vehicleLaunch:   {className: "gbnn-vehicle-launch", radius: 6, color: "#000", weight: 1.5, fillOpacity: 1},
  };

  /**
   * STYLE[kind] in vehicle ``v``'s colour (the stroke too, unless the kind has its own), classed
   * also gbnn-vK: ``path.gbnn-vehicle-track.gbnn-v2`` is vehicle 2's track.
   */
  function vehicleStyle(kind, v, extra) {
    const s = STYLE[kind];
    return {...s, color: s.color || v.colour, fillColor: v.colour, className: `${s.className} gbnn-v${v.number}`,
            ...(extra || {})};
  }

  /**
   * A Leaflet map in element ``el`` over the tiles ``tiles`` ({url, attribution, osm}; default:
   * the page's, see pageTiles), upscaled past their zoom 19. ``map.gbnnBasemap`` says how the
   * tiles fared: {url, loaded, failed, state: "loading" | "ok" | "failed", notice: bool}.
   */
  function baseMap(el, tiles) {
    const t = tiles || pageTiles();
    const map = L.map(el, {zoomSnap: 0.25, maxZoom: 22, preferCanvas: false});
    const layer = L.tileLayer(t.url, {maxNativeZoom: 19, maxZoom: 22, attribution: t.attribution,
                                      referrerPolicy: REFERRER_POLICY}).addTo(map);
    L.control.scale({imperial: false, maxWidth: 160}).addTo(map);
    watchTiles(map, layer, t);
    return map;
  }

  /** The page's file name, for the notice's command line (``FILE.html`` when it has none). */
  function pageFile() {
    const name = location.pathname.split("/").pop();
    try {
      return decodeURIComponent(name) || "FILE.html";
    } catch (err) {
      return name || "FILE.html";
    }
  }

  /**
   * Count the tiles that load and fail; once the first view's tiles have all settled, say what is
   * wrong, if anything (see the file doc). Chromium draws the image body of a 403 answer (OSM's
   * "Referer required" error tile) as a loaded tile, so a page cannot see OSM's refusal; but OSM
   * refuses every page without a Referer, so a file:// page over OSM's tiles shows the notice
   * whatever its tiles did. Over other tiles, a file:// page shows it when none loaded.
   */
  function watchTiles(map, layer, t) {
    const st = map.gbnnBasemap = {url: t.url, loaded: 0, failed: 0, state: "loading", notice: false};
    const NOTE = "no basemap: the tiles did not load";
    let settled = false, noted = false;
    layer.on("tileload", function () {
      st.loaded++;
      if (noted) {  // back online: the tiles are there now
        map.attributionControl.removeAttribution(NOTE);
        noted = false;
      }
    });
    layer.on("tileerror", function () { st.failed++; });
    // "load": every tile of the view has loaded or failed
    layer.on("load", function () {
      st.state = st.loaded > 0 ? "ok" : "failed";
      if (settled) return;
      settled = true;
      const none = st.loaded === 0 && st.failed > 0;
      if (location.protocol === "file:" && navigator.onLine !== false && (t.osm || none)) {
        referrerNotice(t).addTo(map);
        st.notice = true;
      } else if (none && map.attributionControl) {
        map.attributionControl.addAttribution(NOTE);
        noted = true;
      }
    });
  }

  /** The notice of a file:// page whose tiles were refused: why, and the command that fixes it. */
  function referrerNotice(t) {
    const c = L.control({position: "bottomleft"});
    c.onAdd = function () {
      const div = L.DomUtil.create("div", "gbnn-notice");
      div.setAttribute("role", "status");
      div.style.cssText = "background:rgba(255,248,225,.95);padding:4px 8px;max-width:26em;" +
        "font:12px/1.4 system-ui,sans-serif;border:1px solid #c9a227;border-radius:4px";
      const why = t.osm ? "No basemap: OpenStreetMap serves tiles only to pages with a Referer."
        : "No basemap: the tile server refused this page opened from a file (many need a Referer).";
      const cmd = document.createElement("code");
      cmd.textContent = `gbnn-mission view ${pageFile()}`;
      cmd.style.whiteSpace = "nowrap";
      div.appendChild(document.createTextNode(`${why} Open this file with `));
      div.appendChild(cmd);
      L.DomEvent.disableClickPropagation(div);
      return div;
    };
    return c;
  }

  /** ``text`` as a DOM node: names come from the user's files and are never parsed as HTML. */
  function textNode(text) {
    const d = document.createElement("div");
    d.textContent = text;
    return d;
  }

  function tip(layer, text, sticky) {
    layer.bindTooltip(textNode(text), {sticky: !!sticky});
    return layer;
  }

  /**
   * A legend control: ``entries`` are [style name or style, label, "line" | "area" | "dot" |
   * "vehicle", row class name (optional)]; a "vehicle" swatch is its area with its track's colour.
   */
  function legend(map, entries) {
    const c = L.control({position: "bottomright"});
    c.onAdd = function () {
      const div = L.DomUtil.create("div", "gbnn-legend");
      div.style.cssText = "background:rgba(255,255,255,.92);padding:6px 8px;font:12px/1.5 system-ui,sans-serif;" +
        "border-radius:4px;box-shadow:0 1px 4px rgba(0,0,0,.35)";
      for (const [name, label, kind, rowClass] of entries) {
        const s = typeof name === "string" ? STYLE[name] : name;
        const row = document.createElement("div"), sw = document.createElement("span");
        if (rowClass) row.className = rowClass;
        sw.style.cssText = "display:inline-block;width:14px;height:10px;margin-right:6px;vertical-align:middle;";
        if (kind === "vehicle") {
          // properties, not cssText: a colour from a file cannot smuggle in other declarations
          sw.style.background = s.fillColor;
          sw.style.border = "2px solid";
          sw.style.borderColor = s.color;
          sw.style.boxSizing = "border-box";
        } else if (kind === "line") {
          sw.style.borderTop = `${Math.max(2, s.weight || 2)}px ${s.dashArray ? "dashed" : "solid"} ${s.color}`;
          sw.style.height = "0";
        } else if (kind === "dot") {
          sw.style.cssText += `width:10px;border-radius:50%;background:${s.fillColor};border:1px solid ${s.color}`;
        } else {
          sw.style.cssText += `background:${s.fillColor};opacity:${Math.max(0.5, s.fillOpacity || 1)};` +
            `border:1px ${s.dashArray ? "dashed" : "solid"} ${s.color}`;
        }
        row.appendChild(sw);
        row.appendChild(document.createTextNode(label));
        div.appendChild(row);
      }
      return div;
    };
    c.addTo(map);
    return c;
  }

  /** Fit ``map`` to ``bounds``, clear of the legend ``c`` when the map is wide enough for both. */
  function fit(map, bounds, c) {
    const lw = c && c.getContainer() ? c.getContainer().offsetWidth : 0;
    const right = lw && map.getSize().x > 3 * lw ? lw + 20 : 20;
    map.fitBounds(bounds, {paddingTopLeft: [20, 20], paddingBottomRight: [right, 20]});
  }

  /** [lat, lon] rings of a GeoJSON Polygon / MultiPolygon's holes. */
  function holes(geom) {
    const polys = geom.type === "Polygon" ? [geom.coordinates] : geom.type === "MultiPolygon" ? geom.coordinates : [];
    const out = [];
    for (const p of polys) for (const r of p.slice(1)) out.push(r.map(([x, y]) => [y, x]));
    return out;
  }

  /** A GeoJSON geometry as a layer: points become circle markers, the rest paths. */
  function shape(geom, style) {
    return L.geoJSON(geom, {style: () => style, pointToLayer: (_, ll) => L.circleMarker(ll, {radius: 4, ...style})});
  }

  /** "vehicle 2: 76 waypoints, about 64 min, launch +14 s": what the data has of it. */
  function vehicleLabel(v) {
    let text = `vehicle ${v.number}: ${v.waypoint_count} waypoints`;
    if (v.parts > 1) text += ` in ${v.parts} parts`;
    if (typeof v.duration_s === "number") text += `, about ${Math.round(v.duration_s / 60)} min`;
    if (v.launch_delay_s > 0) text += `, launch +${Math.round(v.launch_delay_s)} s`;
    return text;
  }

  /**
   * Each fleet vehicle's layers in its colour, into group(`Vehicle K`): the areas first (under
   * the islands and obstacles drawn next), then in ``rest()`` the tracks, waypoints and launch
   * points over them. Vehicles launched from one point get rings one inside another there, so
   * every one shows. Returns {counts: [per vehicle], areas: [layers], rest}.
   */
  function drawVehicles(map, vehicles, group, renderer) {
    const counts = vehicles.map(v => ({number: v.number, colour: v.colour,
                                       area: 0, track: 0, waypoints: 0, launch: 0}));
    const areas = [];
    vehicles.forEach((v, i) => {
      if (!v.area) return;
      const a = tip(L.geoJSON(v.area, {style: () => vehicleStyle("vehicleArea", v)}),
                    `area of ${vehicleLabel(v)}`, true);
      a.addTo(group(`Vehicle ${v.number}`));
      areas.push(a);
      counts[i].area = a.getLayers().length;
    });
    function rest() {
      vehicles.forEach((v, i) => {
        if (v.track.length >= 2) {
          tip(L.polyline(v.track.map(([x, y]) => [y, x]), vehicleStyle("vehicleTrack", v)),
              `vehicle ${v.number}'s track`, true).addTo(group(`Vehicle ${v.number}`));
          counts[i].track = 1;
        }
      });
      vehicles.forEach((v, i) => {
        const g = group(`Vehicle ${v.number}`);
        for (const w of v.waypoints) {
          tip(L.circleMarker([w.lat, w.lon], vehicleStyle("vehicleWaypoint", v, {renderer})),
              `vehicle ${v.number}, part ${w.part} item ${w.seq} (${w.command}): ` +
              `${w.lat.toFixed(7)}, ${w.lon.toFixed(7)}, z ${w.z} m`).addTo(g);
          counts[i].waypoints++;
        }
      });
      const key = ll => `${ll[0].toFixed(7)},${ll[1].toFixed(7)}`;
      const sharing = {}, seen = {};
      for (const v of vehicles) if (v.launch) sharing[key(v.launch)] = (sharing[key(v.launch)] || 0) + 1;
      vehicles.forEach((v, i) => {
        if (!v.launch) return;
        const [lon, lat] = v.launch, k = key(v.launch);
        const j = seen[k] = (seen[k] || 0) + 1;  // the first of those sharing a point: the outer ring
        const r = STYLE.vehicleLaunch.radius + 3 * (sharing[k] - j);
        const when = v.launch_delay_s > 0 ? `, launches ${Math.round(v.launch_delay_s)} s after the first` : "";
        tip(L.circleMarker([lat, lon], vehicleStyle("vehicleLaunch", v, {radius: r})),
            `vehicle ${v.number}'s launch point = home (item 0): ${lat.toFixed(7)}, ${lon.toFixed(7)}${when}`)
          .addTo(group(`Vehicle ${v.number}`));
        counts[i].launch = 1;
      });
    }
    return {counts, areas, rest};
  }

  /**
   * Draw a planned survey (the plan page's data, built by gbnn_mission/report/webmap.py) on
   * ``map``; returns the counts of what was drawn (the page exposes them as window.gbnnMap):
   * with a fleet, ``vehicles`` holds each vehicle's {number, colour, area, track, waypoints, launch}.
   */
  function drawPlan(map, data) {
    const n = {survey: 0, islands: 0, grown: 0, raw: 0, track: 0, unswept: 0, waypoints: 0, launch: 0, vehicles: []};
    const groups = {};
    const group = name => (groups[name] = groups[name] || L.featureGroup().addTo(map));
    const survey = L.geoJSON(data.survey, {style: () => STYLE.survey, interactive: false});
    survey.addTo(group("Survey area"));
    n.survey = survey.getLayers().length;
    const fleet = data.vehicles || [];
    // thousands of SVG circles make panning slow: past 2000 waypoints they go on a canvas
    const nWaypoints = fleet.reduce((s, v) => s + v.waypoints.length, data.waypoints.length);
    const renderer = nWaypoints > 2000 ? L.canvas() : undefined;
    const fl = drawVehicles(map, fleet, group, renderer);
    n.vehicles = fl.counts;
    for (const ring of holes(data.survey)) {
      tip(L.polygon(ring, STYLE.island), "island (land inside the survey)").addTo(group("Islands"));
      n.islands++;
    }
    const causes = {};
    for (const k of data.keepouts) {
      // no-go areas by cause (a chart's class, shallow water: report/causes.py), each a layer of its own
      const byCause = k.cause && k.cause !== "obstacle" && k.cause !== "island";
      const style = byCause ? { ...STYLE.grown, color: k.colour, fillColor: k.colour } : STYLE.grown;
      tip(shape(k.grown, style), `${k.label}${byCause ? ` [${k.cause}]` : ""}: grown by its clearance of ${k.clearance_m} m`, true)
        .addTo(group(byCause ? `No-go: ${k.cause}` : "Obstacles, grown by their clearance"));
      if (byCause) causes[k.cause] = style;
      n.grown++;
      if (k.raw) {
        tip(shape(k.raw, STYLE.raw), `${k.label} (as given; clearance ${k.clearance_m} m)`, true)
          .addTo(group("Obstacles as given"));
        n.raw++;
      }
    }
    if (data.track.length >= 2) {
      tip(L.polyline(data.track.map(([x, y]) => [y, x]), STYLE.track), "mission track", true)
        .addTo(group("Mission track"));
      n.track = 1;
    }
    if (data.unswept) {
      const share = data.swept_share == null ? "" : ` (${(100 * data.swept_share).toFixed(2)}% of the water swept)`;
      const u = shape(data.unswept, STYLE.unswept);
      tip(u, `water the swath leaves unswept${share}`, true).addTo(group("Unswept water"));
      n.unswept = 1;
    }
    fl.rest();
    const wps = group("Waypoints");
    for (const w of data.waypoints) {
      tip(L.circleMarker([w.lat, w.lon], {...STYLE.waypoint, renderer}),
          `part ${w.part} item ${w.seq} (${w.command}): ${w.lat.toFixed(7)}, ${w.lon.toFixed(7)}, z ${w.z} m`)
        .addTo(wps);
      n.waypoints++;
    }
    if (data.launch) {
      const [lon, lat] = data.launch;
      tip(L.circleMarker([lat, lon], STYLE.launch), `launch point = home (item 0): ${lat.toFixed(7)}, ${lon.toFixed(7)}`)
        .addTo(group("Launch / home"));
      n.launch = 1;
    }
    L.control.layers(null, groups, {collapsed: true}).addTo(map);
    // a vehicle shown again is drawn on top: keep the areas, then the survey, under the rest
    map.on("overlayadd", function () {
      for (const a of fl.areas) if (map.hasLayer(a)) a.bringToBack();
      if (map.hasLayer(survey)) survey.bringToBack();
    });
    const entries = [["survey", "survey area", "area"]];
    if (n.islands) entries.push(["island", "island", "area"]);
    if (n.grown) entries.push(["grown", "obstacle + clearance", "area"]);
    for (const [cause, style] of Object.entries(causes)) entries.push([style, `no-go: ${cause}`, "area"]);
    if (n.raw) entries.push(["raw", "obstacle as given", "area"]);
    if (n.track) entries.push(["track", "mission track", "line"]);
    if (n.unswept) entries.push(["unswept", "water left unswept", "area"]);
    if (n.waypoints) entries.push(["waypoint", `${n.waypoints} waypoints`, "dot"]);
    if (n.launch) entries.push(["launch", "launch / home", "dot"]);
    for (const v of fleet) {
      entries.push([vehicleStyle("vehicleArea", v, {color: v.colour}), vehicleLabel(v), "vehicle", "gbnn-legend-vehicle"]);
    }
    // the survey and the tracks: a launch point off the survey (the dock) stays in view
    const bounds = survey.getBounds();
    for (const t of [data.track, ...fleet.map(v => v.track)]) {
      if (t.length) bounds.extend(L.latLngBounds(t.map(([x, y]) => [y, x])));
    }
    fit(map, bounds, legend(map, entries));
    return n;
  }

  return {TILE_URL, ATTRIBUTION, REFERRER_POLICY, STYLE, pageTiles, baseMap, textNode, tip, legend, fit, holes, shape,
          vehicleStyle, vehicleLabel, drawPlan};
})();
