// Reading a refshade export folder in the browser, and what both pages share: the canvas's
// samples read back, box-filtered to the image size, shown, and handed to whoever drives
// the page (window.refshadeResult). Nothing here is refshade's code: only its files.

export async function fetchJson(url) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: HTTP ${response.status}`);
  return response.json();
}

// mesh.bin as typed arrays, laid out as mesh.json says: positions V x 3, normals V x 3,
// colors V x 4 (only where "colors" is true), faces F x 3, materials F x 1 (one slot per face)
export async function readMesh(base) {
  const header = await fetchJson(`${base}/mesh.json`);
  const response = await fetch(`${base}/mesh.bin`);
  if (!response.ok) throw new Error(`${base}/mesh.bin: HTTP ${response.status}`);
  const bytes = await response.arrayBuffer();
  const mesh = { vertices: header.vertices, triangles: header.triangles };
  for (const entry of header.arrays) {
    const count = entry.shape[0] * entry.shape[1];
    const Kind = entry.dtype === "float32" ? Float32Array : Uint32Array;
    mesh[entry.name] = new Kind(bytes.slice(entry.offset, entry.offset + count * 4));
  }
  return mesh;
}

// The export folder named by ?export=URL (relative to the page), without a trailing slash
export function exportUrl() {
  const given = new URLSearchParams(window.location.search).get("export");
  if (!given) throw new Error("give the export folder: ?export=URL");
  return given.replace(/\/+$/, "");
}

// The drawing buffer's samples (RGBA, row 0 at the bottom, as GL reads them) averaged over
// each supersample x supersample block into an RGB image with row 0 at the top: the box
// filter refshade applies to its own samples
export function resolve(gl, width, height, supersample) {
  const vw = width * supersample, vh = height * supersample;
  const samples = new Uint8Array(vw * vh * 4);
  gl.pixelStorei(gl.PACK_ALIGNMENT, 1);
  gl.readPixels(0, 0, vw, vh, gl.RGBA, gl.UNSIGNED_BYTE, samples);
  const rgb = new Uint8Array(width * height * 3);
  const n = supersample * supersample;
  for (let y = 0; y < height; y++) {
    for (let x = 0; x < width; x++) {
      for (let c = 0; c < 3; c++) {
        let sum = 0;
        for (let j = 0; j < supersample; j++) {
          const row = vh - 1 - (y * supersample + j);          // GL's row 0 is the bottom
          for (let i = 0; i < supersample; i++) sum += samples[(row * vw + x * supersample + i) * 4 + c];
        }
        rgb[(y * width + x) * 3 + c] = Math.round(sum / n);
      }
    }
  }
  return rgb;
}

// Show the image (2-D canvas, CSS-magnified without smoothing) and publish it
export function publish(rgb, width, height, extra = {}) {
  const canvas = document.getElementById("result");
  canvas.width = width;
  canvas.height = height;
  canvas.style.width = `${Math.max(width, 256)}px`;
  const context = canvas.getContext("2d");
  const image = context.createImageData(width, height);
  for (let p = 0; p < width * height; p++) {
    image.data.set(rgb.subarray(p * 3, p * 3 + 3), p * 4);
    image.data[p * 4 + 3] = 255;
  }
  context.putImageData(image, 0, 0);
  let text = "";
  for (let i = 0; i < rgb.length; i += 0x8000) text += String.fromCharCode(...rgb.subarray(i, i + 0x8000));
  window.refshadeResult = { width, height, rgb: btoa(text), ...extra };
}

export function fail(error) {
  document.getElementById("status").textContent = String(error);
  window.refshadeResult = { error: String(error && error.stack ? `${error}\n${error.stack}` : error) };
}
