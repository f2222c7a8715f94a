"""An offline, interactive 3-D view of a :class:`~cqcell.mesh_out.preview.Preview`, as HTML.

three.js and its orbit controls are inlined, as are the mesh arrays (base64), so
the view works from a file on disk, in a notebook and without a network.
"""

from __future__ import annotations

import base64
import html
import json
from functools import cache
from importlib.resources import files

import numpy as np

from ..mesh_out.preview import Preview

_SCRIPT = r"""
(function () {
  const box = document.getElementById(%(id)s);
  const canvas = box.querySelector('canvas');
  const parts = %(parts)s;
  const bytes = (s) => { const b = atob(s); const a = new Uint8Array(b.length); for (let i = 0; i < b.length; i++) a[i] = b.charCodeAt(i); return a.buffer; };
  const renderer = new THREE.WebGLRenderer({canvas: canvas, antialias: true, preserveDrawingBuffer: true});
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf4f5f7);
  const group = new THREE.Group();
  for (const p of parts) {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(bytes(p.vertices)), 3));
    g.setIndex(new THREE.BufferAttribute(new Uint32Array(bytes(p.faces)), 1));
    g.computeVertexNormals();
    const m = new THREE.MeshStandardMaterial({color: p.color, metalness: 0.25, roughness: 0.55,
      transparent: p.opacity < 1, opacity: p.opacity, depthWrite: p.opacity >= 1, side: THREE.DoubleSide});
    const mesh = new THREE.Mesh(g, m);
    mesh.name = p.name;
    group.add(mesh);
  }
  scene.add(group);
  const bb = new THREE.Box3().setFromObject(group);
  const centre = bb.getCenter(new THREE.Vector3());
  const radius = Math.max(bb.getSize(new THREE.Vector3()).length() / 2, 1e-9);
  const camera = new THREE.PerspectiveCamera(35, 1, radius / 100, radius * 100);
  camera.up.set(0, 0, 1);  // CAD parts have Z up
  camera.position.copy(centre).add(new THREE.Vector3(1.2, -1.8, 1.1).normalize().multiplyScalar(radius / Math.sin(THREE.MathUtils.degToRad(17.5))));
  scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 0.75));
  const sun = new THREE.DirectionalLight(0xffffff, 0.7);
  camera.add(sun);
  sun.position.set(1, 2, 1);
  scene.add(camera);
  const controls = new THREE.OrbitControls(camera, canvas);
  controls.target.copy(centre);
  controls.update();
  function draw() {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== Math.round(w * renderer.getPixelRatio()) || canvas.height !== Math.round(h * renderer.getPixelRatio())) {
      renderer.setSize(w, h, false);
      camera.aspect = w / Math.max(h, 1);
      camera.updateProjectionMatrix();
    }
    renderer.render(scene, camera);
  }
  controls.addEventListener('change', draw);
  window.addEventListener('resize', draw);
  draw();
  box.dataset.ready = 'true';
})();
"""


@cache
def _vendor() -> str:
    root = files("cqcell.report") / "vendor"
    return (root / "three.min.js").read_text(encoding="utf-8") + "\n" + (root / "OrbitControls.js").read_text(encoding="utf-8")


def _b64(a: np.ndarray, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=np.dtype(dtype).newbyteorder("<")).tobytes()).decode()


def view_html(preview: Preview, element_id: str = "cqcell-view", height: str = "480px") -> str:
    """An HTML fragment: a canvas, three.js and the script that draws ``preview`` into it."""
    parts = [
        {
            "name": p.name,
            "color": p.color,
            "opacity": p.opacity,
            "vertices": _b64(p.vertices, np.float32),
            "faces": _b64(p.faces, np.uint32),
        }
        for p in preview.parts
        if len(p.faces)
    ]
    caption = f"{preview.triangles:,} triangles; drag to turn, scroll to zoom, right-drag to pan"
    script = _SCRIPT % {"id": json.dumps(element_id), "parts": json.dumps(parts)}
    return (
        f'<div class="view" id="{html.escape(element_id)}"><canvas style="width:100%;height:{height};display:block"></canvas>'
        f"<p class='caption'>{html.escape(caption)}</p></div>"
        f"<script>{_vendor()}</script><script>{script}</script>"
    )


def standalone_html(preview: Preview, title: str = "cqcell lattice", height: str = "480px") -> str:
    """A whole page holding only the view, for a notebook's iframe."""
    return (
        "<!doctype html><html><head><meta charset='utf-8'><meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{html.escape(title)}</title><style>body{{margin:0;font-family:sans-serif}}.caption{{margin:4px;color:#666;font-size:12px}}</style>"
        f"</head><body>{view_html(preview, height=height)}</body></html>"
    )
