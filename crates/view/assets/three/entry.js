// The parts of three.js the replay page uses (crates/view/assets/view.js), bundled by
// scripts/vendor-three.sh into three.bundle.min.js: an IIFE that defines the global THREE.
export {
  BufferAttribute, BufferGeometry, Color, CylinderGeometry, DynamicDrawUsage, GridHelper, Group, InstancedMesh,
  Line, LineBasicMaterial, Matrix4, MeshBasicMaterial, PerspectiveCamera, Quaternion, REVISION, Scene,
  SphereGeometry, Vector3, WebGLRenderer,
} from 'three';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
