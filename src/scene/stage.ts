/** Renderer, lights, floor, desktop camera (OrbitControls) and the XR camera rig. */

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

export class Stage {
  readonly renderer: THREE.WebGLRenderer;
  readonly scene = new THREE.Scene();
  readonly camera = new THREE.PerspectiveCamera(50, 1, 0.05, 100);
  readonly controls: OrbitControls;
  /** the floor plane, for raycasts from the mouse */
  readonly floor: THREE.Mesh;
  /**
   * The XR user's origin in the world: headset and controller poses are relative
   * to it, so the person starts where the actor stands, facing the reactor.
   */
  readonly xrRig = new THREE.Group();
  readonly xrCamera = new THREE.PerspectiveCamera(70, 1, 0.05, 100);

  constructor(container: HTMLElement) {
    this.renderer = new THREE.WebGLRenderer({ antialias: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
    this.renderer.shadowMap.enabled = true;
    this.renderer.shadowMap.type = THREE.PCFSoftShadowMap;
    this.renderer.xr.enabled = true;
    container.appendChild(this.renderer.domElement);

    this.scene.background = new THREE.Color(0xdfe6ee);
    this.scene.fog = new THREE.Fog(0xdfe6ee, 12, 30);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8f99, 1.4));
    const sun = new THREE.DirectionalLight(0xffffff, 2.2);
    sun.position.set(3, 6, 4);
    sun.castShadow = true;
    sun.shadow.mapSize.set(2048, 2048);
    Object.assign(sun.shadow.camera, { left: -4, right: 4, top: 4, bottom: -4, near: 0.5, far: 20 });
    this.scene.add(sun);

    this.floor = new THREE.Mesh(
      new THREE.PlaneGeometry(40, 40).rotateX(-Math.PI / 2),
      new THREE.MeshStandardMaterial({ color: 0xc9ced6, roughness: 0.9 }),
    );
    this.floor.receiveShadow = true;
    this.floor.name = 'floor';
    this.scene.add(this.floor);
    const grid = new THREE.GridHelper(40, 80, 0x7d8796, 0xa9b1bd);
    grid.position.y = 0.001;
    this.scene.add(grid);

    // A three-quarter side view: the two face each other along Z.
    this.camera.position.set(3.6, 1.7, 2.2);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.set(0, 0.85, 0.75);
    // The left button puppets the actor; the camera orbits with the right one.
    this.controls.mouseButtons = { LEFT: null, MIDDLE: THREE.MOUSE.PAN, RIGHT: THREE.MOUSE.ROTATE };
    this.controls.maxPolarAngle = Math.PI * 0.48;
    this.controls.update();

    this.xrRig.add(this.xrCamera);
    this.scene.add(this.xrRig);

    const resize = () => {
      const w = container.clientWidth || window.innerWidth, h = container.clientHeight || window.innerHeight;
      this.renderer.setSize(w, h);
      this.camera.aspect = w / h;
      this.camera.updateProjectionMatrix();
    };
    window.addEventListener('resize', resize);
    resize();
  }

  /** Points the orbit camera at the midpoint of the given points, keeping its direction. */
  frame(points: THREE.Vector3[]): void {
    const box = new THREE.Box3().setFromPoints(points);
    const center = box.getCenter(new THREE.Vector3());
    const radius = Math.max(1.2, box.getSize(new THREE.Vector3()).length() * 0.7);
    const dir = this.camera.position.clone().sub(this.controls.target).normalize();
    const dist = radius / Math.sin((this.camera.fov * Math.PI) / 360);
    this.controls.target.copy(center);
    this.camera.position.copy(center).addScaledVector(dir, dist);
    this.controls.update();
  }

  render(): void {
    this.renderer.render(this.scene, this.renderer.xr.isPresenting ? this.xrCamera : this.camera);
  }
}
