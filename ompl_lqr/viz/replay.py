"""The mission as ONE self-contained HTML file with an interactive 3D replay (opens offline).

The file inlines plotly.js (no network needed), the mission data as a JSON block
``<script type="application/json" id="mission-data">`` and a small script that draws it: the printer
cube, the parts as ellipsoids (waiting at the printer, carried, placed), the robot's base box and arm
links (from ``robot.body_placements(x)``), planned / smoothed / flown paths, and a time slider with a
play button. When the script has drawn the first frame it sets ``data-replay-status="ready"`` and
``data-frames`` on ``<body>`` (tests read them from the DOM of a headless browser).

Payload (``format: "ompl-lqr replay v1"``): ``times`` (F,), ``base`` (F, 12: centre + row-major
rotation), ``arm`` (F, L, 3: joint/link origins to the end-effector), ``parts.centers`` (F, P, 3) and
``parts.status`` (F, P: 0 hidden, 1 waiting, 2 carried, 3 placed), ``parts.semi_axes``, ``printer``
(center, size), ``base_size``, ``paths`` ([{kind, leg, xyz}]), ``legs`` ([{name, kind, part, t0, duration}]).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ..atomic import write_text

FORMAT = "ompl-lqr replay v1"
STATUS_CODES = {"hidden": 0, "waiting": 1, "carried": 2, "placed": 3}
ARM_LINKS = ("arm_proximal_link", "arm_distal_link", "end_effector")
_PAYLOAD_RE = re.compile(r'<script type="application/json" id="mission-data">(.*?)</script>', re.S)


def build_payload(timeline, robot, scenario, trajectories: dict | None = None, frame_step: float = 0.5,
                  base_size=None, replans: list | None = None, keepouts=None) -> dict:
    """The replay's data from a mission :class:`~ompl_lqr.mission.timeline.Timeline`. ``replans``:
    the mission's event records (marked where and when each replan started); ``keepouts``: (an
    EllipsoidSet on the mission clock, the time each appears) of the keep-outs events made."""
    t, xs, _ = timeline.samples(frame_step)
    base, arm, centers, status = [], [], [], []
    links = None
    for tk, x in zip(t, xs):
        placements = robot.body_placements(x)
        if links is None:
            links = [name for name in ARM_LINKS if name in placements]
        T = placements.get("base_link", next(iter(placements.values())))
        base.append(np.r_[T[:3, 3], T[:3, :3].ravel()])
        arm.append([T[:3, 3]] + [placements[name][:3, 3] for name in links])
        ee = robot.end_effector_position(x)
        parts = timeline.part_states(float(tk), ee)
        centers.append([c for _, c in parts])
        status.append([STATUS_CODES[s] for s, _ in parts])
    centers = _drifted_parts(np.asarray(centers, dtype=float).reshape(len(t), -1, 3), status, keepouts, t)
    paths = []
    for leg, kinds in (trajectories or {}).items():
        for kind in ("planned", "smoothed"):
            if kind in kinds:
                paths.append({"kind": kind, "leg": leg, "xyz": _round(kinds[kind].x[:, :3])})
    for t0, traj, index, kind, part in timeline.legs:
        paths.append({"kind": "flown", "leg": f"{index:02d}_{kind}_part{part}", "xyz": _round(traj.x[:, :3])})
    size = base_size if base_size is not None else _base_box(robot)
    return {
        "format": FORMAT,
        "scenario": scenario.name,
        "times": _round(t, 3),
        "base": _round(np.asarray(base).reshape(len(t), 12)),
        "arm": _round(np.asarray(arm).reshape(len(t), -1, 3)),
        "base_size": list(map(float, size)),
        "parts": {"semi_axes": list(scenario.part.semi_axes),
                  "centers": _round(centers),
                  "status": np.asarray(status, dtype=int).reshape(len(t), -1).tolist(),
                  "targets": _round(np.array([p.target for p in timeline.parts]).reshape(-1, 3))},
        "printer": {"center": list(scenario.printer.center), "size": scenario.printer.size},
        "paths": paths,
        "legs": [{"name": f"{i:02d}_{k}_part{p}", "kind": k, "part": int(p), "t0": float(t0),
                  "duration": float(tr.duration)} for t0, tr, i, k, p in timeline.legs],
        "replans": [_replan_mark(r) for r in (replans or [])],
        "keepouts": _event_keepouts(keepouts, t),
    }


def _replan_mark(record: dict) -> dict:
    """Where (the first attempt's predicted start, else none) and when an event was handled, and a label."""
    attempts = record.get("attempts") or []
    label = (f"t={record['time_s']:.1f}s {record['kind']} {record['keepout']}: "
             + ("replanned" + (" (hover)" if record.get("fallback") else "") if record.get("replanned")
                else ("replan FAILED" if record.get("success") is False else "reference still free")))
    return {"t": float(record["time_s"]), "label": label,
            "xyz": attempts[0]["predicted_start"] if attempts else None}


def _drifted_parts(centers: np.ndarray, status, keepouts, t) -> np.ndarray:
    """Placed parts that an event set drifting (``part_<i>`` among the event keep-outs) drawn where
    the drift has taken them, frame by frame."""
    if keepouts is None or not len(keepouts[0]):
        return centers
    ells = keepouts[0]
    moved = ells.centers_at(t, len(t))
    placed = np.asarray(status, dtype=int).reshape(len(t), -1) == STATUS_CODES["placed"]
    for k, name in enumerate(ells.names):
        if name.startswith("part_"):
            i = int(name.removeprefix("part_"))
            centers[placed[:, i], i] = moved[placed[:, i], k]
    return centers


def _event_keepouts(keepouts, t) -> list[dict]:
    """The keep-outs events made (placed parts that drift are drawn as parts, not here)."""
    if keepouts is None or not len(keepouts[0]):
        return []
    ells, since = keepouts
    centers = ells.centers_at(t, len(t))
    return [{"name": name, "since": float(since[k]), "semi_axes": (1.0 / np.sqrt(np.diag(ells.P[k]))).tolist(),
             "centers": _round(centers[:, k])} for k, name in enumerate(ells.names) if not name.startswith("part_")]


def write_replay(path: str | Path, payload: dict, title: str = "ompl-lqr assembly replay") -> Path:
    """Write the self-contained HTML (plotly.js inlined) atomically."""
    from plotly.offline import get_plotlyjs

    data = json.dumps(payload, separators=(",", ":")).replace("</", "<\\/")
    html = (_TEMPLATE.replace("%TITLE%", title)
            .replace("%PLOTLYJS%", get_plotlyjs())
            .replace("%DATA%", data)
            .replace("%APP%", _APP))
    return write_text(path, html)


def extract_payload(html: str) -> dict:
    """The mission data embedded in a replay file's text (for tests and tools)."""
    match = _PAYLOAD_RE.search(html)
    if match is None:
        raise ValueError("no mission-data block in this HTML")
    return json.loads(match.group(1))


def _round(a, digits: int = 4) -> list:
    return np.round(np.asarray(a, dtype=float), digits).tolist()


def _base_box(robot) -> tuple[float, float, float]:
    """Edge lengths of the base's URDF collision box (a cube of the collision sphere's size otherwise)."""
    try:
        from ..scene import RobotGeometry

        for shape in RobotGeometry.from_urdf(robot.urdf).shapes:
            if shape.link == "base_link" and hasattr(shape.geometry, "side"):
                return tuple(float(s) for s in shape.geometry.side)
    except Exception:  # no URDF on disk (a model built in memory): fall back to the sphere's size
        pass
    edge = 2 * robot.collision_radius / np.sqrt(3)
    return (edge, edge, edge)


_TEMPLATE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>%TITLE%</title>
<style>
 body{font-family:sans-serif;margin:0;background:#fafafa}
 #bar{padding:8px 12px;display:flex;gap:12px;align-items:center}
 #slider{flex:1} #plot{width:100vw;height:calc(100vh - 48px)}
</style>
<script>%PLOTLYJS%</script>
</head><body data-replay-status="loading">
<div id="bar"><button id="play">play</button><input id="slider" type="range" min="0" max="0" value="0" step="1">
<span id="clock">t = 0.0 s</span><span id="leg"></span><span id="event" style="color:#8e44ad"></span></div>
<div id="plot"></div>
<script type="application/json" id="mission-data">%DATA%</script>
<script>%APP%</script>
</body></html>
"""

_APP = r"""
(function(){
const D = JSON.parse(document.getElementById('mission-data').textContent);
const F = D.times.length;
function boxMesh(c, R, s){ // 8 corners of a box with edges s, rotation R (row-major 9), centre c
  const xs=[],ys=[],zs=[];
  for (const a of [-1,1]) for (const b of [-1,1]) for (const e of [-1,1]){
    const l=[a*s[0]/2,b*s[1]/2,e*s[2]/2];
    xs.push(c[0]+R[0]*l[0]+R[1]*l[1]+R[2]*l[2]);
    ys.push(c[1]+R[3]*l[0]+R[4]*l[1]+R[5]*l[2]);
    zs.push(c[2]+R[6]*l[0]+R[7]*l[1]+R[8]*l[2]);}
  return {x:xs,y:ys,z:zs};
}
const BI=[0,0,4,4,0,0,2,2,0,0,1,1], BJ=[1,3,5,7,1,5,3,7,2,6,3,7], BK=[3,2,7,6,5,4,7,6,6,4,7,5];
const NU=14, NV=8, SU=[], SI=[], SJ=[], SK=[];
for (let v=0; v<=NV; v++) for (let u=0; u<NU; u++){
  const th=Math.PI*v/NV, ph=2*Math.PI*u/NU; SU.push([Math.sin(th)*Math.cos(ph),Math.sin(th)*Math.sin(ph),Math.cos(th)]);}
for (let v=0; v<NV; v++) for (let u=0; u<NU; u++){
  const a=v*NU+u, b=v*NU+(u+1)%NU, c=(v+1)*NU+u, d=(v+1)*NU+(u+1)%NU;
  SI.push(a,b); SJ.push(b,d); SK.push(c,c);}
function ellipsoid(c, ax){ return {x:SU.map(p=>c[0]+ax[0]*p[0]), y:SU.map(p=>c[1]+ax[1]*p[1]), z:SU.map(p=>c[2]+ax[2]*p[2])}; }
const COLORS={1:'#f39c12',2:'#f1c40f',3:'#7f8c8d'};
const traces=[];
const I3=[1,0,0,0,1,0,0,0,1];
const pc=D.printer.center, ps=D.printer.size;
traces.push(Object.assign({type:'mesh3d',name:'printer',i:BI,j:BJ,k:BK,color:'#2c3e50',opacity:0.5,flatshading:true},
  boxMesh(pc,I3,[ps,ps,ps])));
const style={planned:{color:'#1f77b4',dash:'dot'},smoothed:{color:'#d62728',dash:'dash'},flown:{color:'#2ca02c',dash:'solid'}};
for (const kind of ['planned','smoothed','flown']){
  const x=[],y=[],z=[];
  for (const p of D.paths) if (p.kind===kind){ for (const q of p.xyz){x.push(q[0]);y.push(q[1]);z.push(q[2]);} x.push(null);y.push(null);z.push(null);}
  traces.push({type:'scatter3d',mode:'lines',name:kind,x:x,y:y,z:z,line:{color:style[kind].color,width:kind==='flown'?4:2,dash:style[kind].dash}});
}
const tg=D.parts.targets;
traces.push({type:'scatter3d',mode:'markers',name:'targets',x:tg.map(p=>p[0]),y:tg.map(p=>p[1]),z:tg.map(p=>p[2]),marker:{size:2,color:'#999'}});
const iBase=traces.length;
traces.push(Object.assign({type:'mesh3d',name:'robot base',i:BI,j:BJ,k:BK,color:'#3498db',opacity:0.8,flatshading:true},boxMesh([0,0,0],I3,D.base_size)));
const iArm=traces.length;
traces.push({type:'scatter3d',mode:'lines+markers',name:'arm',x:[],y:[],z:[],line:{color:'#e74c3c',width:8},marker:{size:3,color:'#c0392b'}});
const iParts=traces.length, P=D.parts.status[0]?D.parts.status[0].length:0;
for (let p=0; p<P; p++) traces.push(Object.assign({type:'mesh3d',name:'part '+p,i:SI,j:SJ,k:SK,color:'#f39c12',opacity:0.9,showlegend:p===0,visible:false},
  ellipsoid([0,0,0],D.parts.semi_axes)));
const marks=D.replans||[], withXyz=marks.filter(m=>m.xyz);
if (withXyz.length) traces.push({type:'scatter3d',mode:'markers+text',name:'replans',x:withXyz.map(m=>m.xyz[0]),
  y:withXyz.map(m=>m.xyz[1]),z:withXyz.map(m=>m.xyz[2]),text:withXyz.map(m=>m.label),marker:{size:5,color:'#8e44ad',symbol:'diamond'}});
const iKeep=traces.length, EK=D.keepouts||[];
for (const k of EK) traces.push(Object.assign({type:'mesh3d',name:k.name,i:SI,j:SJ,k:SK,color:'#8e44ad',opacity:0.6,visible:false},
  ellipsoid(k.centers[0],k.semi_axes)));
const layout={margin:{l:0,r:0,t:30,b:0},title:{text:'assembly '+D.scenario},scene:{aspectmode:'data'},legend:{x:0,y:1},uirevision:'keep'};
function frame(f){
  const b=D.base[f], c=[b[0],b[1],b[2]], R=b.slice(3);
  const idx=[iBase,iArm], geo={x:[],y:[],z:[]}, pidx=[], look={visible:[],color:[]};
  const bm=boxMesh(c,R,D.base_size); geo.x.push(bm.x); geo.y.push(bm.y); geo.z.push(bm.z);
  const a=D.arm[f]; geo.x.push(a.map(p=>p[0])); geo.y.push(a.map(p=>p[1])); geo.z.push(a.map(p=>p[2]));
  for (let p=0; p<P; p++){
    const s=D.parts.status[f][p], e=ellipsoid(D.parts.centers[f][p],D.parts.semi_axes);
    idx.push(iParts+p); geo.x.push(e.x); geo.y.push(e.y); geo.z.push(e.z);
    pidx.push(iParts+p); look.visible.push(s>0); look.color.push(COLORS[s]||'#f39c12');
  }
  Plotly.restyle('plot',geo,idx);
  if (P) Plotly.restyle('plot',look,pidx);
  const t=D.times[f]; document.getElementById('clock').textContent='t = '+t.toFixed(1)+' s';
  const leg=D.legs.filter(l=>t>=l.t0-1e-9).pop(); document.getElementById('leg').textContent=leg?('leg '+leg.name):'';
  const mark=marks.filter(m=>t>=m.t-1e-9&&t<m.t+3).pop(); document.getElementById('event').textContent=mark?mark.label:'';
  if (EK.length){ const g={x:[],y:[],z:[],visible:[]}, ids=[];
    EK.forEach((k,n)=>{ const e=ellipsoid(k.centers[f],k.semi_axes); g.x.push(e.x); g.y.push(e.y); g.z.push(e.z);
      g.visible.push(t>=k.since-1e-9); ids.push(iKeep+n); });
    Plotly.restyle('plot',g,ids); }
}
const slider=document.getElementById('slider'); slider.max=Math.max(F-1,0);
slider.addEventListener('input',()=>frame(+slider.value));
let timer=null;
document.getElementById('play').addEventListener('click',function(){
  if (timer){clearInterval(timer);timer=null;this.textContent='play';return;}
  this.textContent='pause';
  timer=setInterval(()=>{ if(+slider.value>=F-1){clearInterval(timer);timer=null;document.getElementById('play').textContent='play';return;}
    slider.value=+slider.value+1; frame(+slider.value);},50);
});
Plotly.newPlot('plot',traces,layout).then(()=>{ if(F>0) frame(0);
  document.body.dataset.frames=String(F); document.body.dataset.replayStatus='ready'; });
})();
"""
