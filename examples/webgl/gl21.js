// A refshade export drawn with WebGL 1: OpenGL 2.1's lighting (section 2.14.1) in GLSL ES
// 1.00, per vertex (what fixed function does: "gouraud", and GL_FLAT's provoking vertex for
// "flat") or per pixel ("phong"), as scene.json's refshade_method says. It reads only
// scene.json, mesh.json and mesh.bin; docs/integrate.md says what each holds.
//
//   ?export=URL            the export folder, relative to this page
//   &mistake=viewer-reversed   a classic mistake, for the tests

import { exportUrl, fail, fetchJson, publish, readMesh, resolve } from "./export.js";

// The lighting of one point, shared by both shaders: c = e_cm + a_cm a_cs + sum over the
// lights of att_i spot_i (a_cm a_cl + (n.l) d_cm d_cl + f_i (n.h)^s s_cm s_cl), clamped to
// [0, 1] (2.14.8). Guarded where GL's arithmetic has no value: a zero normal stays zero
// (emission and ambient only, as refshade draws it), a light at distance 0 gives the zero
// direction and an attenuation denominator floored at 1e-30 (docs/integrate.md).
const LIGHTING = `
uniform vec4 light_position[LIGHTS];          // eye space, as glLight stores it
uniform vec3 light_ambient[LIGHTS], light_diffuse[LIGHTS], light_specular[LIGHTS];
uniform vec3 spot_direction[LIGHTS], attenuation[LIGHTS];
uniform float spot_exponent[LIGHTS], spot_cutoff[LIGHTS];
uniform int light_count;
uniform vec3 global_ambient;
uniform bool local_viewer, phong_highlight, viewer_reversed;

vec3 unit(vec3 v) { float n = length(v); return n > 0.0 ? v / n : vec3(0.0); }
float power(float x, float e) { return e == 0.0 ? 1.0 : pow(max(x, 0.0), e); }   // 0^0 = 1

vec3 lit(vec3 p, vec3 n, vec3 a_cm, vec3 d_cm, vec3 s_cm, vec3 e_cm, float shininess) {
  vec3 v = local_viewer ? unit(-p) : vec3(0.0, 0.0, 1.0);
  if (viewer_reversed) v = -v;
  vec3 c = e_cm + a_cm * global_ambient;
  for (int i = 0; i < LIGHTS; i++) {
    if (i >= light_count) break;
    vec3 l = unit(light_position[i].xyz);
    float att = 1.0;
    if (light_position[i].w != 0.0) {
      vec3 d = light_position[i].xyz / light_position[i].w - p;
      float dist = length(d);
      l = unit(d);
      att = 1.0 / max(attenuation[i].x + attenuation[i].y * dist + attenuation[i].z * dist * dist, 1e-30);
    }
    if (spot_cutoff[i] != 180.0) {
      float cosine = dot(-l, unit(spot_direction[i]));
      att *= cosine >= cos(radians(spot_cutoff[i])) ? power(cosine, spot_exponent[i]) : 0.0;
    }
    float n_l = dot(n, l);
    float highlight = 0.0;
    if (n_l > 0.0) {
      float cosine = phong_highlight ? dot(2.0 * n_l * n - l, v) : dot(n, unit(l + v));
      highlight = power(cosine, shininess);
    }
    c += att * (a_cm * light_ambient[i] + max(n_l, 0.0) * d_cm * light_diffuse[i]
                + highlight * s_cm * light_specular[i]);
  }
  return clamp(c, 0.0, 1.0);
}
`;

// Materials are looked up per vertex (a vertex shader may index uniforms by any integer;
// a fragment shader of GLSL ES 1.00 may not), with glColorMaterial's tracking applied
const MATERIALS = `
uniform vec3 m_ambient[2 * SLOTS], m_diffuse[2 * SLOTS], m_specular[2 * SLOTS], m_emission[2 * SLOTS];
uniform float m_shininess[2 * SLOTS];
uniform vec4 m_tracks[2 * SLOTS];             // 1 where the slot follows the vertex colour
attribute vec3 position, normal, lit_position, lit_normal;
attribute vec4 color;
attribute float material;
uniform mat4 view, projection;

void material_of(int m, out vec3 a, out vec3 d, out vec3 s, out vec3 e, out float shininess) {
  a = mix(m_ambient[m], color.rgb, m_tracks[m].x);
  d = mix(m_diffuse[m], color.rgb, m_tracks[m].y);
  s = mix(m_specular[m], color.rgb, m_tracks[m].z);
  e = mix(m_emission[m], color.rgb, m_tracks[m].w);
  shininess = m_shininess[m];
}
`;

const PER_VERTEX = {
  vertex: `${LIGHTING}${MATERIALS}
uniform bool two_side;
varying vec3 front_color, back_color;
void main() {
  // lit where GL lights it: this corner, or under GL_FLAT the triangle's last vertex
  vec3 p = (view * vec4(lit_position, 1.0)).xyz;
  vec3 n = unit(mat3(view) * lit_normal);      // the view is a rotation and a translation
  int m = 2 * int(material + 0.5);
  vec3 a, d, s, e; float shininess;
  material_of(m, a, d, s, e, shininess);
  front_color = lit(p, n, a, d, s, e, shininess);
  back_color = front_color;
  if (two_side) {
    material_of(m + 1, a, d, s, e, shininess);
    back_color = lit(p, -n, a, d, s, e, shininess);
  }
  gl_Position = projection * view * vec4(position, 1.0);
}`,
  fragment: `
precision highp float;
precision highp int;
uniform bool two_side;
varying vec3 front_color, back_color;
void main() {
  gl_FragColor = vec4(two_side && !gl_FrontFacing ? back_color : front_color, 1.0);
}`,
};

const PER_PIXEL = {
  vertex: `${LIGHTING}${MATERIALS}
varying vec3 eye_position, eye_normal;
varying vec4 front_ambient_shininess, back_ambient_shininess;
varying vec3 front_diffuse, front_specular, front_emission, back_diffuse, back_specular, back_emission;
void main() {
  vec4 p = view * vec4(position, 1.0);
  eye_position = p.xyz;
  eye_normal = mat3(view) * normal;
  int m = 2 * int(material + 0.5);
  vec3 a; float shininess;
  material_of(m, a, front_diffuse, front_specular, front_emission, shininess);
  front_ambient_shininess = vec4(a, shininess);
  material_of(m + 1, a, back_diffuse, back_specular, back_emission, shininess);
  back_ambient_shininess = vec4(a, shininess);
  gl_Position = projection * p;
}`,
  fragment: `
precision highp float;
precision highp int;
${LIGHTING}
uniform bool two_side;
varying vec3 eye_position, eye_normal;
varying vec4 front_ambient_shininess, back_ambient_shininess;
varying vec3 front_diffuse, front_specular, front_emission, back_diffuse, back_specular, back_emission;
void main() {
  vec3 n = unit(eye_normal);                   // renormalised after interpolation
  vec3 c;
  if (two_side && !gl_FrontFacing)
    c = lit(eye_position, -n, back_ambient_shininess.rgb, back_diffuse, back_specular,
            back_emission, back_ambient_shininess.a);
  else
    c = lit(eye_position, n, front_ambient_shininess.rgb, front_diffuse, front_specular,
            front_emission, front_ambient_shininess.a);
  gl_FragColor = vec4(c, 1.0);
}`,
};

const TRACKS = { ambient: [1, 0, 0, 0], diffuse: [0, 1, 0, 0], specular: [0, 0, 1, 0],
                 emission: [0, 0, 0, 1], ambient_and_diffuse: [1, 1, 0, 0] };

function compile(gl, source, lights, slots) {
  const defines = `#define LIGHTS ${lights}\n#define SLOTS ${slots}\n`;
  const program = gl.createProgram();
  for (const [kind, text] of [[gl.VERTEX_SHADER, source.vertex], [gl.FRAGMENT_SHADER, source.fragment]]) {
    const shader = gl.createShader(kind);
    gl.shaderSource(shader, defines + text);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error(`shader: ${gl.getShaderInfoLog(shader)}`);
    gl.attachShader(program, shader);
  }
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(`link: ${gl.getProgramInfoLog(program)}`);
  return program;
}

// GL's matrices arrive as rows; WebGL takes columns (uniformMatrix4fv cannot transpose)
const columns = (rows) => new Float32Array([0, 1, 2, 3].flatMap((c) => rows.map((row) => row[c])));

function setUniforms(gl, program, state, mistake) {
  const at = (name) => gl.getUniformLocation(program, name);
  gl.uniformMatrix4fv(at("view"), false, columns(state.view.matrix));
  gl.uniformMatrix4fv(at("projection"), false, columns(state.projection.matrix));
  gl.uniform1i(at("light_count"), state.lights.length);
  state.lights.forEach((light, i) => {
    gl.uniform4fv(at(`light_position[${i}]`), light.eye_space.position);
    gl.uniform3fv(at(`spot_direction[${i}]`), light.eye_space.spot_direction);
    for (const key of ["ambient", "diffuse", "specular"]) gl.uniform3fv(at(`light_${key}[${i}]`), light[key].slice(0, 3));
    gl.uniform1f(at(`spot_exponent[${i}]`), light.spot_exponent);
    gl.uniform1f(at(`spot_cutoff[${i}]`), light.spot_cutoff);
    gl.uniform3f(at(`attenuation[${i}]`), light.constant_attenuation, light.linear_attenuation,
                 light.quadratic_attenuation);
  });
  const model = state.light_model;
  gl.uniform3fv(at("global_ambient"), model.ambient.slice(0, 3));
  gl.uniform1i(at("local_viewer"), model.local_viewer ? 1 : 0);
  gl.uniform1i(at("two_side"), model.two_side ? 1 : 0);
  gl.uniform1i(at("phong_highlight"), state.specular_model === "phong" ? 1 : 0);
  gl.uniform1i(at("viewer_reversed"), mistake === "viewer-reversed" ? 1 : 0);
  state.materials.forEach((material, slot) => {
    const cm = material.color_material;
    ["front", "back"].forEach((side, s) => {
      const m = 2 * slot + s;
      for (const key of ["ambient", "diffuse", "specular", "emission"]) gl.uniform3fv(at(`m_${key}[${m}]`), material[side][key].slice(0, 3));
      gl.uniform1f(at(`m_shininess[${m}]`), material[side].shininess);
      const follows = cm && (cm.face === side || cm.face === "front_and_back");
      gl.uniform4fv(at(`m_tracks[${m}]`), follows ? TRACKS[cm.mode] : [0, 0, 0, 0]);
    });
  });
}

// Every corner of every triangle its own vertex: its position, and the position and normal
// it is lit with (under GL_FLAT the triangle's last vertex: the provoking one, 2.14.7)
function corners(mesh, flat) {
  const count = mesh.triangles * 3;
  const out = { position: new Float32Array(count * 3), lit_position: new Float32Array(count * 3),
                lit_normal: new Float32Array(count * 3), normal: new Float32Array(count * 3),
                color: new Float32Array(count * 4).fill(1), material: new Float32Array(count) };
  for (let f = 0; f < mesh.triangles; f++) {
    const last = mesh.faces[f * 3 + 2];
    for (let k = 0; k < 3; k++) {
      const corner = f * 3 + k, v = mesh.faces[corner], lit = flat ? last : v;
      for (let c = 0; c < 3; c++) {
        out.position[corner * 3 + c] = mesh.positions[v * 3 + c];
        out.normal[corner * 3 + c] = mesh.normals[v * 3 + c];
        out.lit_position[corner * 3 + c] = mesh.positions[lit * 3 + c];
        out.lit_normal[corner * 3 + c] = mesh.normals[lit * 3 + c];
      }
      if (mesh.colors) for (let c = 0; c < 4; c++) out.color[corner * 4 + c] = mesh.colors[lit * 4 + c];
      out.material[corner] = mesh.materials[f];
    }
  }
  return out;
}

export async function draw(base, mistake) {
  const state = await fetchJson(`${base}/scene.json`);
  const mesh = await readMesh(base);
  const [, , vw, vh] = state.viewport;               // already the sample grid: N x the image
  const [width, height] = state.image;
  const canvas = document.createElement("canvas");
  canvas.width = vw;
  canvas.height = vh;
  const gl = canvas.getContext("webgl", { antialias: false, preserveDrawingBuffer: true, alpha: false,
                                          depth: true, premultipliedAlpha: false });
  if (!gl) throw new Error("no WebGL 1 context");
  const perPixel = state.refshade_method === "phong";
  const program = compile(gl, perPixel ? PER_PIXEL : PER_VERTEX, Math.max(state.lights.length, 1),
                          Math.max(state.materials.length, 1));
  gl.useProgram(program);
  setUniforms(gl, program, state, mistake);
  const data = corners(mesh, state.shade_model === "flat");
  for (const [name, values] of Object.entries(data)) {
    const where = gl.getAttribLocation(program, name);
    if (where < 0) continue;                         // a shader that does not read it
    gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ARRAY_BUFFER, values, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(where);
    gl.vertexAttribPointer(where, values.length / (mesh.triangles * 3) || 1, gl.FLOAT, false, 0, 0);
  }
  gl.viewport(0, 0, vw, vh);
  gl.clearColor(...state.clear_color);
  gl.clearDepth(1.0);
  gl.enable(gl.DEPTH_TEST);
  gl.depthFunc(gl.LESS);
  gl.frontFace(gl.CCW);
  if (state.cull !== "none") {
    gl.enable(gl.CULL_FACE);
    gl.cullFace(state.cull === "back" ? gl.BACK : gl.FRONT);
  }
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  if (mesh.triangles) gl.drawArrays(gl.TRIANGLES, 0, mesh.triangles * 3);
  gl.finish();
  return { rgb: resolve(gl, width, height, state.supersample), width, height,
           shading: perPixel ? "per pixel" : "per vertex" };
}

const mistake = new URLSearchParams(window.location.search).get("mistake");
draw(exportUrl(), mistake).then(({ rgb, width, height, shading }) => {
  document.getElementById("status").textContent = `${width} x ${height}, lit ${shading}`;
  publish(rgb, width, height, { shading });
}).catch(fail);
