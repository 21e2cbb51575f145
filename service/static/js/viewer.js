// The 3D view: three.js (from npm, served under /vendor/three) showing a GLB from the API, with orbit controls.
// Loaded on demand, so the 2D tabs work even where three.js is not installed.

let modules = null;

async function loadThree() {
  if (!modules) {
    const [THREE, controls, loader] = await Promise.all([
      import("three"),
      import("three/addons/controls/OrbitControls.js"),
      import("three/addons/loaders/GLTFLoader.js"),
    ]);
    modules = { THREE, OrbitControls: controls.OrbitControls, GLTFLoader: loader.GLTFLoader };
  }
  return modules;
}

export class Viewer {
  constructor(canvas) {
    this.canvas = canvas;
    this.ready = null;
    this.model = null;
  }

  init() {
    if (!this.ready) this.ready = this.create();
    return this.ready;
  }

  async create() {
    const { THREE, OrbitControls } = await loadThree();
    this.THREE = THREE;
    const renderer = new THREE.WebGLRenderer({ canvas: this.canvas, antialias: true, preserveDrawingBuffer: true });
    renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    renderer.setClearColor(0xeef1f5, 1);
    this.renderer = renderer;
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(40, 4 / 3, 0.01, 1000);
    this.camera.position.set(12, 9, 14);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x8090a0, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.8);
    sun.position.set(10, 20, 12);
    this.scene.add(sun);
    const back = new THREE.DirectionalLight(0xffffff, 0.6);
    back.position.set(-12, -6, -10);
    this.scene.add(back);
    this.controls = new OrbitControls(this.camera, this.canvas);
    this.controls.enableDamping = false;
    this.controls.addEventListener("change", () => this.render());
    new ResizeObserver(() => this.resize()).observe(this.canvas);
    this.resize();
  }

  resize() {
    const width = this.canvas.clientWidth;
    const height = this.canvas.clientHeight;
    if (!width || !height || !this.renderer) return;
    this.renderer.setSize(width, height, false);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  render() {
    if (this.renderer) this.renderer.render(this.scene, this.camera);
  }

  // Shows the GLB (an ArrayBuffer from GET /v1/models/{id}/mesh?format=glb); returns the triangle count.
  async show(glb, { frame = true } = {}) {
    await this.init();
    const { THREE, GLTFLoader } = modules;
    const gltf = await new Promise((resolve, reject) => new GLTFLoader().parse(glb, "", resolve, reject));
    if (this.model) {
      this.scene.remove(this.model);
      this.model.traverse((node) => {
        if (node.isMesh) {
          node.geometry.dispose();
          for (const material of [].concat(node.material)) material.dispose();
        }
      });
    }
    this.model = gltf.scene;
    let triangles = 0;
    this.model.traverse((node) => {
      if (!node.isMesh) return;
      if (!node.geometry.attributes.normal) node.geometry.computeVertexNormals();
      const index = node.geometry.index;
      triangles += (index ? index.count : node.geometry.attributes.position.count) / 3;
      node.material = new THREE.MeshStandardMaterial({
        color: node.material && node.material.color ? node.material.color : new THREE.Color(0x6f8fb8),
        metalness: 0.1,
        roughness: 0.55,
        side: THREE.DoubleSide,
      });
    });
    this.scene.add(this.model);
    if (frame) this.frame();
    this.render();
    return triangles;
  }

  frame() {
    const { THREE } = modules;
    const box = new THREE.Box3().setFromObject(this.model);
    if (box.isEmpty()) return;
    const centre = box.getCenter(new THREE.Vector3());
    const size = box.getSize(new THREE.Vector3()).length() || 1;
    const direction = new THREE.Vector3(0.8, 0.55, 1).normalize();
    this.camera.position.copy(centre).addScaledVector(direction, size * 1.35);
    this.camera.near = size / 200;
    this.camera.far = size * 20;
    this.camera.updateProjectionMatrix();
    this.controls.target.copy(centre);
    this.controls.update();
  }
}
