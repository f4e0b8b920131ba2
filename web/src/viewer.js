// The 3D view: three.js scene with orbit controls, the surface (shaded, wireframe, coloured by
// mean curvature or by component), the boundary curves and the editor's handles. Frames are
// decoded here from .glb (Draco or plain).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { DRACOLoader } from 'three/addons/loaders/DRACOLoader.js';
import { colour, curvatureRange } from './colormap.js';
import { vertexComponents } from './geometry.js';

const COMPONENT_COLOURS = [0x4e79a7, 0xf28e2b, 0x59a14f, 0xe15759, 0x76b7b2, 0xedc948, 0xb07aa1, 0xff9da7];

export class Viewer {
  constructor(container, { dracoPath }) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setClearColor(0xf4f5f7, 1);
    container.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1000);
    this.camera.position.set(3.2, -4.2, 2.6);
    this.camera.up.set(0, 0, 1);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.addEventListener('change', () => this.requestRender());
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x8090a0, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(2, -3, 5);
    this.camera.add(sun);  // a headlight-like key light that follows the orbit
    this.scene.add(this.camera);

    this.material = new THREE.MeshStandardMaterial({
      vertexColors: true, side: THREE.DoubleSide, roughness: 0.6, metalness: 0.0,
      polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1,
    });
    this.wireMaterial = new THREE.MeshBasicMaterial({ color: 0x1d2733, wireframe: true, transparent: true, opacity: 0.35 });
    this.surface = null;
    this.wire = null;
    this.curves = new THREE.Group();
    this.scene.add(this.curves);
    this.handles = new THREE.Group();
    this.scene.add(this.handles);
    this.supports = new THREE.Group();  // support surfaces: translucent, drawn after the film
    this.scene.add(this.supports);
    this.overlays = new THREE.Group();  // curves measured on the frames (cables)
    this.scene.add(this.overlays);

    this.options = { colour: 'curvature', wireframe: true, shaded: true };
    this.stats = { vertices: 0, faces: 0, components: 0, range: null };
    this.renders = 0;

    const draco = new DRACOLoader();
    draco.setDecoderPath(dracoPath);
    this.loader = new GLTFLoader();
    this.loader.setDRACOLoader(draco);
    this.decoding = false;
    this.pendingFrame = null;
    this.onSurface = () => {};

    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
  }

  resize() {
    const w = Math.max(1, this.container.clientWidth), h = Math.max(1, this.container.clientHeight);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  requestRender() {
    if (this.renderQueued) return;
    this.renderQueued = true;
    requestAnimationFrame(() => {
      this.renderQueued = false;
      this.renderer.render(this.scene, this.camera);
      this.renders += 1;
    });
  }

  /** Decodes a .glb frame; while one decodes, only the newest waiting frame is kept. */
  pushFrame(buffer) {
    if (this.decoding) {
      this.pendingFrame = buffer;
      return;
    }
    this.decoding = true;
    this.loader.parse(buffer, '', (gltf) => {
      let geometry = null;
      gltf.scene.traverse((o) => { if (o.isMesh && !geometry) geometry = o.geometry; });
      if (geometry) this.setGeometry(geometry, gltf.scene.userData || {});
      this.nextFrame();
    }, (err) => {
      console.error('frame decode failed', err);
      this.nextFrame();
    });
  }

  nextFrame() {
    this.decoding = false;
    const next = this.pendingFrame;
    this.pendingFrame = null;
    if (next) this.pushFrame(next);
  }

  /** Shows a surface geometry (position, normal, optional _curvature, index). */
  setGeometry(geometry, extras = {}) {
    if (this.surface) {
      this.scene.remove(this.surface, this.wire);
      this.surface.geometry.dispose();
    }
    if (!geometry.attributes.normal) geometry.computeVertexNormals();
    const n = geometry.attributes.position.count;
    geometry.setAttribute('color', new THREE.BufferAttribute(new Float32Array(3 * n), 3));
    this.surface = new THREE.Mesh(geometry, this.material);
    this.wire = new THREE.Mesh(geometry, this.wireMaterial);
    this.scene.add(this.surface, this.wire);
    const index = geometry.index ? geometry.index.array : Uint32Array.from({ length: n }, (_, i) => i);
    this.components = vertexComponents(index, n);
    this.stats = { vertices: n, faces: index.length / 3, components: this.components.count, range: null, extras };
    this.recolour();
    this.applyOptions();
    this.onSurface(this.stats, geometry);
  }

  clearSurface() {
    if (!this.surface) return;
    this.scene.remove(this.surface, this.wire);
    this.surface.geometry.dispose();
    this.surface = this.wire = null;
    this.stats = { vertices: 0, faces: 0, components: 0, range: null };
    this.requestRender();
  }

  setOptions(options) {
    Object.assign(this.options, options);
    this.recolour();
    this.applyOptions();
  }

  applyOptions() {
    if (this.surface) {
      this.surface.visible = this.options.shaded;
      this.wire.visible = this.options.wireframe;
      this.wireMaterial.opacity = this.options.shaded ? 0.3 : 0.85;
    }
    this.requestRender();
  }

  recolour() {
    if (!this.surface) return;
    const g = this.surface.geometry;
    const colours = g.attributes.color.array;
    const n = g.attributes.position.count;
    const curvature = g.attributes._curvature;
    this.stats.range = null;
    if (this.options.colour === 'curvature' && curvature) {
      const range = curvatureRange(curvature.array);
      this.stats.range = range;
      for (let i = 0; i < n; ++i) {
        const c = colour((curvature.array[i] - range.lo) / (range.hi - range.lo));
        colours.set(c, 3 * i);
      }
    } else if (this.options.colour === 'mode' && g.attributes._mode) {
      // The lowest stability mode (scaled to max |u| = 1): -1 blue, 0 white-ish, +1 red.
      const mode = g.attributes._mode.array;
      for (let i = 0; i < n; ++i) colours.set(colour((Math.max(-1, Math.min(1, mode[i])) + 1) / 2), 3 * i);
    } else if (this.options.colour === 'components') {
      const c = new THREE.Color();
      for (let i = 0; i < n; ++i) {
        c.setHex(COMPONENT_COLOURS[Math.max(0, this.components.id[i]) % COMPONENT_COLOURS.length]);
        colours.set([c.r, c.g, c.b], 3 * i);
      }
    } else {
      for (let i = 0; i < n; ++i) colours.set([0.72, 0.78, 0.86], 3 * i);
    }
    g.attributes.color.needsUpdate = true;
    this.requestRender();
  }

  /**
   * Draws each boundary: a closed point loop, or {points, closed, colour, dashed, opacity}
   * (open polylines, cables, a process's target curves, body outlines).
   */
  setCurves(loops) {
    Viewer.drawLines(this.curves, loops);
    this.requestRender();
  }

  /** Curves measured on the frames (a cable's current path), drawn over the boundaries. */
  setOverlays(lines) {
    Viewer.drawLines(this.overlays, lines);
    this.requestRender();
  }

  static drawLines(group, items) {
    for (const c of group.children) { c.geometry.dispose(); c.material.dispose(); }
    group.clear();
    for (const item of items) {
      const it = Array.isArray(item) ? { points: item, closed: true } : item;
      if (!it.points || it.points.length < 2) continue;
      const g = new THREE.BufferGeometry().setFromPoints(it.points.map((p) => new THREE.Vector3(...p)));
      const colour = it.colour === undefined ? 0xd0002a : it.colour;
      const opacity = it.opacity === undefined ? 1 : it.opacity;
      const mat = it.dashed
        ? new THREE.LineDashedMaterial({ color: colour, dashSize: it.dashed, gapSize: it.dashed, transparent: opacity < 1, opacity })
        : new THREE.LineBasicMaterial({ color: colour, transparent: opacity < 1, opacity });
      const line = it.closed ? new THREE.LineLoop(g, mat) : new THREE.Line(g, mat);
      if (it.dashed) line.computeLineDistances();
      group.add(line);
    }
  }

  /**
   * Draws the support surfaces ({type: plane | sphere | cylinder, ...}, geometry.js) about the
   * scene centre: a plane as a translucent sheet with a grid (the table), a sphere or cylinder
   * as a translucent solid. `extent` is the scene's radius.
   */
  setSupports(surfaces, center, extent) {
    for (const o of this.supports.children) { o.geometry.dispose(); o.material.dispose(); }
    this.supports.clear();
    const c = new THREE.Vector3(...center);
    const sheet = () => new THREE.MeshBasicMaterial({ color: 0x8a9bb0, transparent: true, opacity: 0.18, side: THREE.DoubleSide, depthWrite: false });
    for (const s of surfaces) {
      if (s.type === 'plane') {
        const n = new THREE.Vector3(...s.normal).normalize();
        if (!(n.lengthSq() > 0)) continue;
        const p0 = new THREE.Vector3(...s.point);
        const at = c.clone().sub(n.clone().multiplyScalar(c.clone().sub(p0).dot(n)));  // centre on the plane
        const size = 4 * extent;
        const plane = new THREE.Mesh(new THREE.PlaneGeometry(size, size), sheet());
        plane.quaternion.setFromUnitVectors(new THREE.Vector3(0, 0, 1), n);
        plane.position.copy(at);
        const grid = new THREE.GridHelper(size, 20, 0x5a6b80, 0x9aa8b8);
        grid.material.transparent = true;
        grid.material.opacity = 0.5;
        grid.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), n);
        grid.position.copy(at);
        this.supports.add(plane, grid);
      } else if (s.type === 'sphere') {
        const m = new THREE.Mesh(new THREE.SphereGeometry(s.radius, 48, 24), sheet());
        m.position.set(...s.center);
        this.supports.add(m);
      } else if (s.type === 'cylinder') {
        const a = new THREE.Vector3(...s.axis).normalize();
        if (!(a.lengthSq() > 0)) continue;
        const p0 = new THREE.Vector3(...s.point);
        const m = new THREE.Mesh(new THREE.CylinderGeometry(s.radius, s.radius, 4 * extent, 48, 1, true), sheet());
        m.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), a);
        m.position.copy(p0.clone().add(a.clone().multiplyScalar(c.clone().sub(p0).dot(a))));
        this.supports.add(m);
      }
    }
    this.requestRender();
  }

  /** Points the camera at a sphere (centre, radius), keeping the viewing direction. */
  fit(center, radius) {
    const r = Math.max(radius, 1e-3);
    const dir = this.camera.position.clone().sub(this.controls.target).normalize();
    this.controls.target.set(...center);
    const dist = (r / Math.sin((this.camera.fov * Math.PI) / 360)) * 1.15;
    this.camera.position.copy(this.controls.target).addScaledVector(dir, dist);
    this.camera.near = dist / 100;
    this.camera.far = dist * 100;
    this.camera.updateProjectionMatrix();
    this.controls.update();
    this.requestRender();
  }

  /** The surface's bounding sphere, or null. */
  surfaceBounds() {
    if (!this.surface) return null;
    this.surface.geometry.computeBoundingSphere();
    const s = this.surface.geometry.boundingSphere;
    return { center: [s.center.x, s.center.y, s.center.z], radius: s.radius };
  }
}
