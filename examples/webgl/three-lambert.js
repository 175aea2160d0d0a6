// A refshade export's scene.gltf drawn by three.js (the npm package, pinned in package.json)
// with MeshLambertMaterial, and the compensations that make three.js's Lambert OpenGL's:
//
// 1. Light intensity: three.js's Lambert reflects albedo / pi of a light's color x intensity
//    (BRDF_Lambert in its shader chunks), GL's reflects d_cm x d_cl (OpenGL 2.1, 2.14.1).
//    refshade's glTF already writes intensity = pi x d_cl (the glTF convention), so the
//    GLTFLoader's lights are used as they come.
// 2. Attenuation: the GLTFLoader gives point and spot lights decay 2 (1/d^2, as glTF says).
//    GL's default attenuation (1, 0, 0) is no decay: decay 0. (0, 0, k_q) is decay 2 with
//    the intensity divided by k_q, as the export writes it. Other mixtures cannot be drawn.
// 3. Ambient: glTF and MeshLambertMaterial have no ambient term. GL's, a_cm x a_cs plus
//    a_cm x a_cl x att for each light, is constant over a surface where the light's
//    attenuation and spot factor are (directional lights, or no decay and no cone), so it
//    goes into the emissive colour with GL's emission.
// 4. Output: three.js encodes its output as sRGB by default; refshade's check reads linear
//    values unless told --encoding srgb. This page writes linear values
//    (LinearSRGBColorSpace), or sRGB with &encoding=srgb (check with --encoding srgb).
// 5. Per pixel: MeshLambertMaterial lights every fragment: export with --method phong.
//
// What no compensation reaches is listed in window.refshadeResult.not_drawable (and on the
// page): GL's highlights (MeshLambertMaterial has none), a spot exponent, back materials,
// one-sided lighting of back faces, ambient colour that follows the vertex colour, vertices
// without a normal.
//
//   ?export=URL [&encoding=srgb]

import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { exportUrl, fail, publish, resolve } from "./export.js";

const any = (rgb) => rgb.slice(0, 3).some((v) => v !== 0);

// What of the GL state three.js's MeshLambertMaterial cannot draw, however compensated
export function notDrawable(state, materials, lost) {
  const reasons = [];
  const model = state.light_model;
  if (materials.some((m) => any(m.front.specular) || (model.two_side && any(m.back.specular)))
      && state.lights.some((light) => any(light.specular))) reasons.push("specular highlights");
  if (model.two_side && materials.some((m) => JSON.stringify(m.front) !== JSON.stringify(m.back))) {
    reasons.push("back materials under two-sided lighting");
  }
  if (state.cull === "front") reasons.push("cull front (three.js's BackSide reverses the normal)");
  if (lost.some((line) => line.startsWith("one-sided lighting"))) reasons.push("one-sided lighting of back faces");
  // GL lights a zero normal with emission and ambient only; glTF holds unit normals, and
  // three.js would normalise a zero one to NaN
  if (lost.some((line) => line.includes("without a normal"))) reasons.push("vertices without a normal");
  const ambientLit = materials.some((m) => any(m.front.ambient) || any(m.back.ambient));
  state.lights.forEach((light, i) => {
    if (light.eye_space.position[3] === 0) return;
    const [kc, kl, kq] = [light.constant_attenuation, light.linear_attenuation, light.quadratic_attenuation];
    if (kl !== 0 || (kc !== 0 && kq !== 0)) reasons.push(`light ${i}: attenuation ${kc}, ${kl}, ${kq}`);
    if (light.spot_cutoff !== 180 && light.spot_exponent !== 0) reasons.push(`light ${i}: spot exponent`);
    if (ambientLit && any(light.ambient) && (kq !== 0 || light.spot_cutoff !== 180)) {
      reasons.push(`light ${i}: ambient light that varies over a surface`);
    }
  });
  const ambient = any(model.ambient) || state.lights.some((light) => any(light.ambient));
  for (const m of materials) {
    const cm = m.color_material;
    if (!cm) continue;
    if (cm.mode !== "diffuse" && !(cm.mode === "ambient_and_diffuse" && !ambient)) {
      reasons.push(`glColorMaterial ${cm.mode} (three.js's vertex colours multiply the diffuse colour only)`);
    }
  }
  return [...new Set(reasons)];
}

// GL's ambient and emission terms, constant over each surface: the emissive colour
function emissive(state, material) {
  const out = material.emission.slice(0, 3);
  for (let c = 0; c < 3; c++) {
    let ambient = state.light_model.ambient[c];
    for (const light of state.lights) {
      const att = light.eye_space.position[3] === 0 ? 1 : 1 / light.constant_attenuation;
      if (Number.isFinite(att)) ambient += light.ambient[c] * att;
    }
    out[c] += material.ambient[c] * ambient;
  }
  return new THREE.Color().setRGB(...out, THREE.LinearSRGBColorSpace);
}

export async function draw(base, encoding) {
  const gltf = await new GLTFLoader().loadAsync(`${base}/scene.gltf`);
  const document = gltf.parser.json;
  const state = document.extras.refshade;
  const materials = document.materials.map((m) => m.extras.refshade);
  const reasons = notDrawable(state, materials, document.extras.not_expressible);
  const [, , vw, vh] = state.viewport;               // already the sample grid
  const [width, height] = state.image;

  gltf.scene.updateMatrixWorld(true);
  const camera = gltf.cameras[0];
  const lights = [];
  gltf.scene.traverse((object) => {
    if (object.isLight) lights.push(object);
    if (object.isMesh) {
      const gl = object.material.userData.refshade;   // the glMaterial values, from extras
      object.material = new THREE.MeshLambertMaterial({
        color: new THREE.Color().setRGB(...gl.front.diffuse.slice(0, 3), THREE.LinearSRGBColorSpace),
        emissive: emissive(state, gl.front),
        side: object.material.side,                    // doubleSided, as the export says
        vertexColors: object.material.vertexColors,
      });
    }
  });
  // GLTFLoader's lights come in glTF's order (nodes GL_LIGHT0, GL_LIGHT1, ...)
  for (const light of lights) {
    const gl = state.lights[parseInt(light.name.replace("GL_LIGHT", ""), 10)];
    if ((light.isPointLight || light.isSpotLight) && gl.quadratic_attenuation === 0) light.decay = 0;
  }

  const canvas = window.document.createElement("canvas");
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true,
                                             alpha: false });
  renderer.setPixelRatio(1);
  renderer.setSize(vw, vh, false);
  renderer.toneMapping = THREE.NoToneMapping;
  renderer.outputColorSpace = encoding === "srgb" ? THREE.SRGBColorSpace : THREE.LinearSRGBColorSpace;
  const [r, g, b] = state.clear_color;
  renderer.setClearColor(new THREE.Color().setRGB(r, g, b, THREE.LinearSRGBColorSpace), 1);
  renderer.render(gltf.scene, camera);
  const gl = renderer.getContext();
  gl.finish();
  return { rgb: resolve(gl, width, height, state.supersample), width, height, reasons,
           cameras: gltf.cameras.length, lights: lights.length, three: THREE.REVISION };
}

const encoding = new URLSearchParams(window.location.search).get("encoding") || "linear";
draw(exportUrl(), encoding).then(({ rgb, width, height, reasons, cameras, lights, three }) => {
  window.document.getElementById("status").textContent =
    `three.js r${three}: ${width} x ${height}, ${lights} lights, ${encoding} output` +
    (reasons.length ? `; not GL's here: ${reasons.join("; ")}` : "");
  publish(rgb, width, height, { not_drawable: reasons, cameras, lights, encoding, three });
}).catch(fail);
