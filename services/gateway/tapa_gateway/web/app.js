// TaPA web page: plain JS against the gateway's HTTP API (no CDN, no build step).
"use strict";
const $ = (id) => document.getElementById(id);
let current = null;

async function api(path, options = {}) {
  const response = await fetch(path, options);
  const body = await response.json().catch(() => ({}));
  if (!response.ok) throw new Error(`${body.code || response.status}: ${body.message || response.statusText}`);
  return body;
}

function showError(message) { const el = $("error"); el.textContent = message; el.hidden = !message; }

async function loadScenes() {
  try {
    const reply = await api("/v1/scenes");
    const select = $("scene");
    select.innerHTML = "";
    for (const s of reply.scenes) {
      const option = document.createElement("option");
      option.value = s.scene; option.textContent = `${s.scene} — ${s.room}`;
      select.appendChild(option);
    }
    select.value = reply.scenes.some((s) => s.scene === "FloorPlan201") ? "FloorPlan201" : reply.scenes[0].scene;
  } catch (err) { showError(`cannot list scenes: ${err.message}`); }
}

async function loadHealth() {
  try {
    const h = await api("/healthz");
    const down = Object.entries(h.services).filter(([, ids]) => !ids.length).map(([s]) => s);
    $("health").textContent = down.length ? `down: ${down.join(", ")}` : "all services up";
  } catch (err) { $("health").textContent = "gateway unreachable"; }
}

function setProgress(event) {
  const bar = event.total ? `<progress max="${event.total}" value="${event.done}"></progress>` : "";
  $("progress").innerHTML = `${bar}${event.stage}${event.total ? ` ${event.done}/${event.total}` : ""} ${event.message || ""}`;
}

function renderPlan(reply) {
  const list = $("plan");
  list.innerHTML = "";
  for (const step of reply.plan.steps) {
    const li = document.createElement("li");
    const action = document.createElement("span"); action.className = "action"; action.textContent = step.action;
    const text = document.createElement("span"); text.textContent = ` ${step.text.replace(/^\S+\s*/, "")} `;
    const targets = document.createElement("span"); targets.className = "targets";
    targets.textContent = `(Target: ${step.targets.join(", ")})`;
    li.append(action, text, targets);
    list.appendChild(li);
  }
  $("plan-meta").textContent = `${reply.plan.model} · seed ${reply.plan.seed} · grammar ${reply.plan.grammar ? "on" : "off"}`
    + ` · ${(reply.timings.total_s || 0).toFixed(1)} s · request ${reply.request_id}`;
}

async function renderObjects(scene, objects) {
  let truth = null;
  try { truth = (await api(`/v1/scenes/${scene}/truth`)).types; } catch (err) { truth = null; }
  const list = $("objects");
  list.innerHTML = "";
  const detected = new Set(objects);
  const add = (name, cls) => { const li = document.createElement("li"); li.textContent = name; li.className = cls; list.appendChild(li); };
  for (const name of objects) add(name, !truth || truth.includes(name) ? "ok" : "fp");
  if (truth) for (const name of truth) if (!detected.has(name)) add(name, "miss");
  $("objects-count").textContent = `${objects.length} detected${truth ? `, ${truth.length} in scene` : ""}`;
}

function renderViews(scene, poses) {
  const box = $("views");
  box.innerHTML = "";
  const shown = poses.slice(0, 48);
  for (const p of shown) {
    const fig = document.createElement("figure");
    const img = document.createElement("img");
    img.loading = "lazy";
    img.alt = `view at x=${p.x} z=${p.z} rotation ${p.rotation}`;
    img.src = `/v1/scenes/${scene}/view.jpg?x=${p.x}&z=${p.z}&rotation=${p.rotation}&horizon=${p.horizon}`;
    const cap = document.createElement("figcaption");
    cap.textContent = `(${p.x.toFixed(2)}, ${p.z.toFixed(2)}) ${Math.round(p.rotation)}°`;
    fig.append(img, cap);
    box.appendChild(fig);
  }
  $("views-count").textContent = poses.length > shown.length ? `${shown.length} of ${poses.length}` : `${poses.length}`;
}

async function renderScene(scene) {
  try {
    const stored = await api(`/v1/scenes/${scene}/objects`);
    const img = $("map");
    img.src = `/v1/scenes/${scene}/map.png?t=${stored.created_at}`;
    img.hidden = false;
    renderViews(scene, stored.poses || []);
  } catch (err) { /* objects given directly: no exploration to show */ }
}

async function submit(event) {
  event.preventDefault();
  showError("");
  $("submit").disabled = true;
  $("plan").innerHTML = "";
  $("plan-meta").textContent = "";
  const scene = $("scene").value;
  const body = {
    instruction: $("instruction").value, scene, strategy: $("strategy").value,
    options: { grammar: $("grammar").checked },
  };
  try {
    const accepted = await api("/v1/plans?wait=false", {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
    });
    current = accepted.id;
    const source = new EventSource(accepted.links.events);
    source.addEventListener("Progress", (e) => setProgress(JSON.parse(e.data)));
    source.addEventListener("GatewayPlanReply", async (e) => {
      source.close();
      const reply = JSON.parse(e.data);
      $("progress").textContent = "done";
      renderPlan(reply);
      await renderObjects(scene, reply.objects);
      await renderScene(scene);
      $("submit").disabled = false;
    });
    source.addEventListener("ErrorReply", (e) => {
      source.close();
      const err = JSON.parse(e.data);
      showError(`${err.code}: ${err.message}`);
      $("progress").textContent = "";
      $("submit").disabled = false;
    });
    source.onerror = () => { if (source.readyState === EventSource.CLOSED) $("submit").disabled = false; };
  } catch (err) {
    showError(err.message);
    $("submit").disabled = false;
  }
}

$("plan-form").addEventListener("submit", submit);
loadScenes();
loadHealth();
setInterval(loadHealth, 10000);
