// skyreg/serve/web_page.cc: see web_page.h.
#include "skyreg/serve/web_page.h"

namespace skyreg {

const char* ServeWebPage() {
  return R"HTML(<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>skyreg serve</title>
<style>
body { font-family: sans-serif; margin: 2em auto; max-width: 52em; color: #222; }
#drop { border: 3px dashed #888; border-radius: 12px; padding: 3em; text-align: center; }
#drop.over { border-color: #27c; background: #eef5ff; }
table { border-collapse: collapse; margin-top: 1em; }
td, th { border-bottom: 1px solid #ddd; padding: 0.3em 0.8em; text-align: left; }
#status { font-weight: bold; margin-top: 1em; }
.failure { color: #b00; } .success { color: #070; }
</style>
</head>
<body>
<h1>skyreg serve</h1>
<p>Drop an image (FITS, JPEG, PNG, TIFF) or an .xyls star list: it is solved blind by skyreg
through the nova.astrometry.net API this server speaks (docs/serve.md).</p>
<p><label>API key (only if the server was started with --api-key):
<input id="apikey" type="password" size="24"></label></p>
<div id="drop">Drop a file here, or <input id="file" type="file"></div>
<div id="status"></div>
<div id="result"></div>
<script>
"use strict";
const $ = (id) => document.getElementById(id);
function pad(n, w) { return String(n).padStart(w, "0"); }
function hms(ra) {
  let s = ((ra % 360) + 360) % 360 / 15 * 3600;
  const h = Math.floor(s / 3600); s -= h * 3600;
  const m = Math.floor(s / 60); s -= m * 60;
  return pad(h, 2) + ":" + pad(m, 2) + ":" + s.toFixed(3).padStart(6, "0");
}
function dms(dec) {
  const sign = dec < 0 ? "-" : "+";
  let s = Math.abs(dec) * 3600;
  const d = Math.floor(s / 3600); s -= d * 3600;
  const m = Math.floor(s / 60); s -= m * 60;
  return sign + pad(d, 2) + ":" + pad(m, 2) + ":" + s.toFixed(2).padStart(5, "0");
}
function text(tag, content) { const e = document.createElement(tag); e.textContent = content; return e; }
function row(table, key, value) {
  const tr = document.createElement("tr");
  tr.appendChild(text("th", key)); tr.appendChild(text("td", value));
  table.appendChild(tr);
}
function setStatus(message, cls) { const s = $("status"); s.textContent = message; s.className = cls || ""; }
function show(job, info) {
  const out = $("result");
  out.replaceChildren();
  const name = info.original_filename ? " (" + info.original_filename + ")" : "";
  if (info.status === "failure") {
    setStatus("job " + job + name + ": not solved: " + (info.error_message || "failure"), "failure");
    return;
  }
  if (info.status !== "success") { setStatus("job " + job + name + ": " + info.status + " ..."); return false; }
  setStatus("job " + job + name + ": solved", "success");
  const c = info.calibration, t = document.createElement("table");
  t.id = "calibration";
  row(t, "centre (RA, Dec)", c.ra.toFixed(6) + ", " + c.dec.toFixed(6) + " deg");
  row(t, "centre (h:m:s, d:m:s)", hms(c.ra) + ", " + dms(c.dec));
  row(t, "pixel scale", c.pixscale.toFixed(4) + " arcsec/px");
  row(t, "field", (c.width_arcsec / 3600).toFixed(3) + " x " + (c.height_arcsec / 3600).toFixed(3) + " deg");
  row(t, "orientation", "up is " + c.orientation.toFixed(3) + " deg E of N");
  row(t, "parity", c.parity > 0 ? "+1 (det CD >= 0)" : "-1 (det CD < 0)");
  row(t, "named stars", (info.objects_in_field || []).join(", ") || "none");
  out.appendChild(t);
  const links = document.createElement("p");
  for (const [label, path] of [["WCS", "wcs_file"], ["new FITS", "new_fits_file"], [".corr", "corr_file"], [".rdls", "rdls_file"]]) {
    const a = text("a", label); a.href = "/" + path + "/" + job; a.className = "download";
    links.appendChild(a); links.appendChild(document.createTextNode(" "));
  }
  out.appendChild(links);
  const img = document.createElement("img");  // a star list has no picture: removed on error
  img.id = "annotated"; img.style.maxWidth = "100%";
  img.alt = "the solve: matched stars circled, named stars, constellation lines, RA/Dec grid";
  img.onerror = () => img.remove();
  img.src = "/annotated_display/" + job;
  out.appendChild(img);
  return true;
}
async function watch(job) {
  for (;;) {
    const info = await (await fetch("/api/jobs/" + job + "/info")).json();
    if (info.status === "success" || info.status === "failure") { show(job, info); return; }
    show(job, info);
    await new Promise((r) => setTimeout(r, 300));
  }
}
async function send(file) {
  setStatus("uploading " + file.name + " ...");
  $("result").replaceChildren();
  const form = (json) => { const f = new FormData(); f.append("request-json", JSON.stringify(json)); return f; };
  const login = await (await fetch("/api/login", { method: "POST", body: form({ apikey: $("apikey").value || "page" }) })).json();
  if (login.status !== "success") { setStatus("login refused: " + login.errormessage, "failure"); return; }
  const body = form({ session: login.session });
  body.append("file", file, file.name);
  const response = await fetch("/api/upload", { method: "POST", body: body });
  if (response.status === 413) { setStatus(file.name + ": larger than the server's upload limit", "failure"); return; }
  const up = await response.json();
  if (up.status !== "success") { setStatus("upload refused: " + up.errormessage, "failure"); return; }
  history.replaceState(null, "", "/?job=" + up.subid);
  watch(up.subid);
}
const drop = $("drop");
drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", (e) => {
  e.preventDefault(); drop.classList.remove("over");
  if (e.dataTransfer.files.length) send(e.dataTransfer.files[0]);
});
$("file").addEventListener("change", (e) => { if (e.target.files.length) send(e.target.files[0]); });
const asked = new URLSearchParams(location.search).get("job");
if (asked && /^[0-9]{1,9}$/.test(asked)) watch(Number(asked));
</script>
</body>
</html>
)HTML";
}

}  // namespace skyreg
