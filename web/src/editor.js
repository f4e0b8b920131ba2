// Drag handles for the boundaries: a ring's centre, radius and normal, a polyline's points (the
// ends of an open polyline carry the cable ends that meet them), an on_surface boundary's
// contact-circle centre and radius, a cluster body's centre. A drag moves the handle in the
// plane through it facing the camera and reports the edit through onEdit(index, final).
import * as THREE from 'three';
import { ringPoint, sub, dot, norm, normalize, add, scale, cross, rotateBetween, surfaceClosestPoint,
  contactCirclePoints } from './geometry.js';

const COLOURS = { center: 0xff8800, radius: 0x0077cc, normal: 0x22aa44, point: 0x8844cc, body: 0xc0306a, table: 0x777777 };
const MAX_POINT_HANDLES = 400;

export class BoundaryEditor {
  constructor(viewer, getBoundaries, onEdit, getBodies = () => [], getSupport = () => null) {
    this.viewer = viewer;
    this.getBoundaries = getBoundaries;
    this.getBodies = getBodies;
    this.getSupport = getSupport;
    this.onEdit = onEdit;
    this.size = 0.04;
    this.enabled = true;
    this.raycaster = new THREE.Raycaster();
    this.drag = null;
    const el = viewer.renderer.domElement;
    el.addEventListener('pointerdown', (e) => this.down(e));
    el.addEventListener('pointermove', (e) => this.move(e));
    el.addEventListener('pointerup', (e) => this.up(e));
    el.addEventListener('pointercancel', (e) => this.up(e));
  }

  /** Rebuilds every handle from the boundaries (call after any edit). */
  refresh() {
    const group = this.viewer.handles;
    for (const h of group.children) h.geometry.dispose();
    group.clear();
    if (!this.enabled) { this.viewer.requestRender(); return; }
    const sphere = new THREE.SphereGeometry(1, 12, 8);
    const add3 = (p, kind, b, k) => {
      const m = new THREE.Mesh(sphere, new THREE.MeshBasicMaterial({ color: COLOURS[kind] }));
      m.position.set(...p);
      m.scale.setScalar(this.size * (kind === 'point' ? 0.45 : 1));
      m.userData = { kind, b, k };
      group.add(m);
    };
    this.getBoundaries().forEach((b, i) => {
      if (b.type === 'circle') {
        add3(b.center, 'center', i);
        add3(ringPoint(b, Math.PI / 4), 'radius', i);
        const tip = add(b.center, scale(b.frameNormal || normalize(b.normal), 0.5 * Math.abs(b.radius)));
        add3(tip, 'normal', i);
        const g = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(...b.center), new THREE.Vector3(...tip)]);
        group.add(new THREE.Line(g, new THREE.LineBasicMaterial({ color: COLOURS.normal })));
      } else if (b.type === 'on_surface') {
        add3(surfaceClosestPoint(b.surface, b.center), 'center', i);
        add3(contactCirclePoints(b, 8)[1], 'radius', i);
      } else if (b.type === 'polyline' && b.points.length <= MAX_POINT_HANDLES) {
        b.points.forEach((p, k) => add3(p, 'point', i, k));
      }
    });
    this.getBodies().forEach((body, i) => add3(body.center, 'body', i));
    // A cluster's table: its point, dragged along the normal.
    const table = this.getSupport();
    if (table && table.type === 'plane' && this.getBodies().length) add3(table.point, 'table', -1);
    this.viewer.requestRender();
  }

  ray(e) {
    const r = this.viewer.renderer.domElement.getBoundingClientRect();
    const ndc = new THREE.Vector2(((e.clientX - r.left) / r.width) * 2 - 1, -((e.clientY - r.top) / r.height) * 2 + 1);
    this.raycaster.setFromCamera(ndc, this.viewer.camera);
    return this.raycaster;
  }

  down(e) {
    if (!this.enabled || e.button !== 0) return;
    const targets = this.viewer.handles.children.filter((h) => h.isMesh);
    const hit = this.ray(e).intersectObjects(targets, false)[0];
    if (!hit) return;
    const normal = new THREE.Vector3();
    this.viewer.camera.getWorldDirection(normal);
    this.drag = {
      handle: hit.object,
      plane: new THREE.Plane().setFromNormalAndCoplanarPoint(normal, hit.object.position.clone()),
      offset: hit.object.position.clone().sub(hit.point),
    };
    this.viewer.controls.enabled = false;
    this.viewer.renderer.domElement.setPointerCapture(e.pointerId);
    e.preventDefault();
  }

  move(e) {
    if (!this.drag) return;
    const p = new THREE.Vector3();
    if (!this.ray(e).ray.intersectPlane(this.drag.plane, p)) return;
    p.add(this.drag.offset);
    this.apply(this.drag.handle.userData, [p.x, p.y, p.z]);
    this.onEdit(this.drag.handle.userData.b, false);
  }

  up(e) {
    if (!this.drag) return;
    const { b } = this.drag.handle.userData;
    this.drag = null;
    this.viewer.controls.enabled = true;
    try { this.viewer.renderer.domElement.releasePointerCapture(e.pointerId); } catch { /* not captured */ }
    this.onEdit(b, true);
  }

  /** Applies a handle moved to p to its boundary. */
  apply({ kind, b, k }, p) {
    if (kind === 'body') {
      this.getBodies()[b].center = p;
      return;
    }
    if (kind === 'table') {
      const table = this.getSupport();
      const n = normalize(table.normal);
      table.point = add(table.point, scale(n, dot(sub(p, table.point), n)));
      return;
    }
    const bd = this.getBoundaries()[b];
    if (bd.type === 'on_surface') {
      if (kind === 'center') bd.center = surfaceClosestPoint(bd.surface, p);
      else bd.radius = Math.max(1e-3, norm(sub(surfaceClosestPoint(bd.surface, p), surfaceClosestPoint(bd.surface, bd.center))));
    } else if (kind === 'center') {
      bd.center = p;
    } else if (kind === 'radius') {
      const d = sub(p, bd.center);
      const inPlane = sub(d, scale(bd.normal, dot(d, bd.normal)));
      bd.radius = Math.max(1e-3, norm(inPlane));
    } else if (kind === 'normal') {
      setRingNormal(bd, sub(p, bd.center));
    } else if (kind === 'point') {
      const old = bd.points[k];
      bd.points[k] = p;
      // An open polyline's end is a cable's end too: the loop stays closed.
      if (bd.closed === false && (k === 0 || k === bd.points.length - 1)) {
        for (const c of this.getBoundaries()) {
          if (c.type !== 'cable') continue;
          if (norm(sub(c.from, old)) < 1e-12) c.from = p.slice();
          if (norm(sub(c.to, old)) < 1e-12) c.to = p.slice();
        }
      }
    }
  }
}

/** Sets a ring's normal, turning its frame (u, v) by the smallest rotation. */
/** The normal is kept as given (the server judges it); the frame follows a non-zero one. */
export function setRingNormal(ring, normal) {
  ring.normal = normal.slice();
  if (!(norm(normal) > 0) || !normal.every(Number.isFinite)) return;
  const from = ring.frameNormal || normalize(cross(ring.u, ring.v));
  const n = normalize(normal);
  ring.u = normalize(rotateBetween(ring.u, from, n));
  ring.v = normalize(rotateBetween(ring.v, from, n));
  ring.frameNormal = n;
}
