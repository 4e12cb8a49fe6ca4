// Play a glTF file's animation clip in three.js and write the world-space vertex positions
// of every mesh, evaluated on the CPU the way three.js's shaders do (morph targets, then
// skinning: Mesh.getVertexPosition / SkinnedMesh.applyBoneTransform, then matrixWorld).
//
//   node play.mjs FILE OUT [--clip N] [--times t0,t1,...]
//
// OUT receives float64 little-endian positions, frames x vertices x 3 (meshes in scene
// traversal order, each primitive's vertices in its accessor order). One JSON line on
// stdout describes them: {"frames", "vertices", "meshes": [...], "clips": [...]}.
// --clip -1 (the default when the file has no animation) poses the scene at rest.
// Images are never decoded: the geometry does not depend on them, and Node has no DOM.
import { readFileSync, writeFileSync } from 'node:fs';
import { AnimationMixer, LoopOnce, Texture, Vector3 } from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';

function fail(message) {
	process.stderr.write(`play.mjs: ${message}\n`);
	process.exit(2);
}

const args = process.argv.slice(2);
const positional = [];
let clipIndex = null;
let times = [0];
for (let i = 0; i < args.length; i++) {
	if (args[i] === '--clip') clipIndex = Number(args[++i]);
	else if (args[i] === '--times') times = args[++i].split(',').map(Number);
	else positional.push(args[i]);
}
if (positional.length !== 2) fail('usage: node play.mjs FILE OUT [--clip N] [--times t0,t1,...]');
if (times.some((t) => !Number.isFinite(t))) fail(`--times must be finite numbers, got ${times}`);
const [file, out] = positional;

// A plugin that answers every texture with an empty one, before the loader tries to decode it.
class NoImages {
	constructor() {
		this.name = 'rigkit_no_images';
	}
	loadTexture() {
		return Promise.resolve(new Texture());
	}
}

const bytes = readFileSync(file);
const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
const dir = file.includes('/') ? file.slice(0, file.lastIndexOf('/') + 1) : './';
const loader = new GLTFLoader();
loader.register(() => new NoImages());

// three.js resolves external buffers with fetch(); Node's fetch has no file: URLs, so
// read them here (a relative uri resolves against the file's folder).
const nodeFetch = globalThis.fetch;
globalThis.fetch = async (url, options) => {
	const u = typeof url === 'string' ? url : url.url; // FileLoader passes a Request
	if (u.startsWith('data:') || u.startsWith('blob:') || /^https?:/.test(u)) return nodeFetch(url, options);
	const body = readFileSync(decodeURIComponent(u.startsWith('file:') ? new URL(u).pathname : u));
	return new Response(body);
};

// FileLoader reports download progress with the DOM's ProgressEvent, which Node lacks.
globalThis.ProgressEvent ??= class ProgressEvent extends Event {
	constructor(type, init = {}) {
		super(type);
		Object.assign(this, init);
	}
};

const gltf = await new Promise((resolve, reject) => loader.parse(data, dir, resolve, reject)).catch((e) =>
	fail(`cannot load ${file}: ${e && e.message ? e.message : e}`),
);
const scene = gltf.scene;
const clips = gltf.animations;
if (clipIndex === null) clipIndex = clips.length ? 0 : -1;
if (clipIndex >= clips.length || clipIndex < -1) fail(`--clip ${clipIndex}: the file has ${clips.length} clips`);

const meshes = [];
scene.traverse((o) => {
	if (o.isMesh && o.geometry.attributes.position) meshes.push(o);
});
const nVertices = meshes.reduce((n, m) => n + m.geometry.attributes.position.count, 0);

const mixer = new AnimationMixer(scene);
let action = null;
if (clipIndex >= 0) {
	action = mixer.clipAction(clips[clipIndex]);
	action.setLoop(LoopOnce, 1); // glTF holds the last key past the end; a repeating action would wrap
	action.clampWhenFinished = true;
}

const result = new Float64Array(times.length * nVertices * 3);
const v = new Vector3();
let o = 0;
for (const t of times) {
	if (action) {
		action.reset().play(); // a clamped (paused) action would not move on the next setTime
		mixer.setTime(t);
	}
	scene.updateMatrixWorld(true);
	for (const mesh of meshes) {
		if (mesh.isSkinnedMesh) mesh.skeleton.update();
		const count = mesh.geometry.attributes.position.count;
		for (let i = 0; i < count; i++) {
			mesh.getVertexPosition(i, v); // morphs, then bones for a SkinnedMesh
			v.applyMatrix4(mesh.matrixWorld);
			result[o++] = v.x;
			result[o++] = v.y;
			result[o++] = v.z;
		}
	}
}
writeFileSync(out, Buffer.from(result.buffer));
process.stdout.write(
	JSON.stringify({
		frames: times.length,
		vertices: nVertices,
		meshes: meshes.map((m) => ({ name: m.name, vertices: m.geometry.attributes.position.count, skinned: !!m.isSkinnedMesh })),
		clips: clips.map((c) => ({ name: c.name, duration: c.duration })),
	}) + '\n',
);
