/*
 * draw_export: draw a refshade export folder with fixed-function OpenGL through OSMesa.
 *
 *     draw_export EXPORT_DIR OUT.png [OUT-VERTICES.bin]
 *
 * Reads only EXPORT_DIR/gl.txt (the GL calls, one per line, in order) and
 * EXPORT_DIR/mesh.bin (raw little-endian arrays). Writes an 8-bit RGB PNG, row 0 at the
 * top, and, if asked, the lit colour of every vertex (front, back) as GL computes it,
 * read back through feedback mode (OpenGL 2.1 section 5.3), as float32 V x 2 x 3.
 *
 * It calls nothing of refshade's: it is the kind of program a user porting a renderer
 * writes. Build: cc -O2 -o draw_export draw_export.c -lOSMesa -lm
 *
 * MISTAKE_AMBIENT_MISSING, if defined at compile time, leaves the ambient light out (the
 * light model's and every light's): the conformance suite must then fail with
 * `ambient-missing` named.
 */
#include <GL/osmesa.h>
#include <GL/gl.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_LINE 4096

typedef struct {
    float front[5][4], back[5][4]; /* ambient, diffuse, specular, emission; [4][0] shininess */
    int color_face, color_mode;    /* 0: GL_COLOR_MATERIAL off */
} Material;

static const char *KEYS[] = {"ambient", "diffuse", "specular", "emission", "shininess"};

static void fail(const char *what, const char *detail) {
    fprintf(stderr, "draw_export: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    exit(2);
}

static GLenum side_enum(const char *s) {
    if (!strcmp(s, "front")) return GL_FRONT;
    if (!strcmp(s, "back")) return GL_BACK;
    return GL_FRONT_AND_BACK;
}

static GLenum mode_enum(const char *s) {
    if (!strcmp(s, "ambient")) return GL_AMBIENT;
    if (!strcmp(s, "diffuse")) return GL_DIFFUSE;
    if (!strcmp(s, "specular")) return GL_SPECULAR;
    if (!strcmp(s, "emission")) return GL_EMISSION;
    return GL_AMBIENT_AND_DIFFUSE;
}

static GLenum light_param(const char *s) {
    static const struct { const char *name; GLenum e; } P[] = {
        {"position", GL_POSITION}, {"spot_direction", GL_SPOT_DIRECTION},
        {"ambient", GL_AMBIENT}, {"diffuse", GL_DIFFUSE}, {"specular", GL_SPECULAR},
        {"spot_exponent", GL_SPOT_EXPONENT}, {"spot_cutoff", GL_SPOT_CUTOFF},
        {"constant_attenuation", GL_CONSTANT_ATTENUATION},
        {"linear_attenuation", GL_LINEAR_ATTENUATION},
        {"quadratic_attenuation", GL_QUADRATIC_ATTENUATION}};
    for (size_t i = 0; i < sizeof P / sizeof *P; i++)
        if (!strcmp(s, P[i].name)) return P[i].e;
    fail("unknown light parameter", s);
    return 0;
}

static int floats(const char *text, float *out, int most) {
    int n = 0, used;
    while (n < most && sscanf(text, "%f%n", &out[n], &used) == 1) { text += used; n++; }
    return n;
}

/* -- PNG: stored (uncompressed) deflate blocks, CRC-32 and Adler-32 by hand -------------- */

static uint32_t crc_table[256];

static uint32_t crc(uint32_t c, const unsigned char *p, size_t n) {
    if (!crc_table[1])
        for (uint32_t i = 0; i < 256; i++) {
            uint32_t k = i;
            for (int j = 0; j < 8; j++) k = k & 1 ? 0xedb88320u ^ (k >> 1) : k >> 1;
            crc_table[i] = k;
        }
    c = ~c;
    while (n--) c = crc_table[(c ^ *p++) & 0xff] ^ (c >> 8);
    return ~c;
}

static void put32(unsigned char *p, uint32_t v) {
    p[0] = v >> 24; p[1] = v >> 16; p[2] = v >> 8; p[3] = v;
}

static void chunk(FILE *f, const char *type, const unsigned char *data, size_t n) {
    unsigned char head[8], tail[4];
    put32(head, (uint32_t)n);
    memcpy(head + 4, type, 4);
    uint32_t c = crc(crc(0, head + 4, 4), data, n);
    put32(tail, c);
    fwrite(head, 1, 8, f); fwrite(data, 1, n, f); fwrite(tail, 1, 4, f);
}

static void write_png(const char *path, const unsigned char *rgb, int w, int h) {
    size_t raw_n = (size_t)h * (3 * (size_t)w + 1);
    unsigned char *raw = malloc(raw_n);
    for (int y = 0; y < h; y++) {
        raw[y * (3 * (size_t)w + 1)] = 0;
        memcpy(raw + y * (3 * (size_t)w + 1) + 1, rgb + (size_t)y * 3 * w, 3 * (size_t)w);
    }
    size_t blocks = raw_n / 65535 + 1, z_n = 2 + raw_n + 5 * blocks + 4;
    unsigned char *z = malloc(z_n), *q = z;
    *q++ = 0x78; *q++ = 0x01;
    uint32_t a = 1, b = 0;
    for (size_t i = 0; i < raw_n; i++) { a = (a + raw[i]) % 65521; b = (b + a) % 65521; }
    for (size_t off = 0; ; off += 65535) {
        size_t n = raw_n - off < 65535 ? raw_n - off : 65535;
        *q++ = off + n >= raw_n;
        *q++ = n & 0xff; *q++ = n >> 8; *q++ = ~n & 0xff; *q++ = (~n >> 8) & 0xff;
        memcpy(q, raw + off, n); q += n;
        if (off + n >= raw_n) break;
    }
    put32(q, (b << 16) | a); q += 4;
    FILE *f = fopen(path, "wb");
    if (!f) fail("cannot write", path);
    static const unsigned char sig[8] = {137, 'P', 'N', 'G', 13, 10, 26, 10};
    unsigned char ihdr[13] = {0};
    put32(ihdr, w); put32(ihdr + 4, h);
    ihdr[8] = 8; ihdr[9] = 2;
    fwrite(sig, 1, 8, f);
    chunk(f, "IHDR", ihdr, 13);
    chunk(f, "IDAT", z, (size_t)(q - z));
    chunk(f, "IEND", NULL, 0);
    fclose(f);
    free(raw); free(z);
}

/* -- the mesh ------------------------------------------------------------------------- */

typedef struct {
    long vertices, triangles;
    int has_colors;
    float *positions, *normals, *colors;
    uint32_t *faces, *materials;
} MeshData;

static void *read_array(FILE *f, size_t count, const char *path) {
    void *p = malloc(count * 4 + 4);
    if (fread(p, 4, count, f) != count) fail("short mesh file", path);
    return p;
}

static void read_mesh(const char *path, MeshData *m) {
    FILE *f = fopen(path, "rb");
    if (!f) fail("cannot read", path);
    m->positions = read_array(f, 3 * m->vertices, path);
    m->normals = read_array(f, 3 * m->vertices, path);
    m->colors = m->has_colors ? read_array(f, 4 * m->vertices, path) : NULL;
    m->faces = read_array(f, 3 * m->triangles, path);
    m->materials = read_array(f, m->triangles, path);
    fclose(f);
}

static void apply_material(const Material *mt, int as_back_only) {
    glDisable(GL_COLOR_MATERIAL);
    for (int k = 0; k < 4; k++) {
        glMaterialfv(as_back_only ? GL_FRONT_AND_BACK : GL_FRONT,
                     k == 0 ? GL_AMBIENT : k == 1 ? GL_DIFFUSE : k == 2 ? GL_SPECULAR : GL_EMISSION,
                     as_back_only ? mt->back[k] : mt->front[k]);
        if (!as_back_only)
            glMaterialfv(GL_BACK, k == 0 ? GL_AMBIENT : k == 1 ? GL_DIFFUSE : k == 2 ? GL_SPECULAR
                         : GL_EMISSION, mt->back[k]);
    }
    glMaterialf(as_back_only ? GL_FRONT_AND_BACK : GL_FRONT, GL_SHININESS,
                as_back_only ? mt->back[4][0] : mt->front[4][0]);
    if (!as_back_only) glMaterialf(GL_BACK, GL_SHININESS, mt->back[4][0]);
    if (mt->color_face) {
        GLenum face = (GLenum)mt->color_face;
        if (as_back_only) {
            if (face == GL_FRONT) return;        /* the back material does not track the colour */
            face = GL_FRONT_AND_BACK;
        }
        glColorMaterial(face, (GLenum)mt->color_mode);
        glEnable(GL_COLOR_MATERIAL);
    }
}

/* The lit colour of every vertex, front then back, through feedback: each vertex drawn as
 * a point (points are lit with the front material, 2.14.1), the back pass (two-sided
 * lighting only; else a back face shows the front colour) with the back material as the
 * front one and the normal reversed. The projection only decides clipping,
 * so a box around every eye-space position keeps every point. */
static void lit_vertices(const MeshData *m, const Material *mats, int nmat, const char *out,
                         const float *view, int two_side) {
    long v = m->vertices;
    float *lit = calloc((size_t)v * 6 + 1, sizeof(float));
    uint32_t *vmat = calloc((size_t)v + 1, sizeof(uint32_t));
    for (long t = 0; t < m->triangles; t++)
        for (int k = 0; k < 3; k++) vmat[m->faces[3 * t + k]] = m->materials[t];
    double reach = 1.0;
    for (long i = 0; i < v; i++)
        for (int r = 0; r < 3; r++) {
            double e = view[12 + r];
            for (int c = 0; c < 3; c++) e += view[4 * c + r] * m->positions[3 * i + c];
            if (fabs(e) + 1.0 > reach) reach = fabs(e) + 1.0;
        }
    glMatrixMode(GL_PROJECTION);
    glPushMatrix();
    glLoadIdentity();
    glOrtho(-2 * reach, 2 * reach, -2 * reach, 2 * reach, -2 * reach, 2 * reach);
    glMatrixMode(GL_MODELVIEW);
    const long batch = 4096;
    GLfloat *buffer = malloc(sizeof(GLfloat) * 8 * batch);
    for (int side = 0; side < (two_side ? 2 : 1); side++)
        for (long start = 0; start < v; start += batch) {
            long end = start + batch < v ? start + batch : v;
            glFeedbackBuffer((GLsizei)(8 * batch), GL_3D_COLOR, buffer);
            glRenderMode(GL_FEEDBACK);
            long current = -1;
            for (long i = start; i < end; i++) {
                if ((long)vmat[i] != current) {
                    current = vmat[i];
                    if (current >= nmat) fail("material slot out of range", NULL);
                    apply_material(&mats[current], side);
                }
                glBegin(GL_POINTS);
                if (m->colors) glColor4fv(m->colors + 4 * i);
                float s = side ? -1.0f : 1.0f;
                glNormal3f(s * m->normals[3 * i], s * m->normals[3 * i + 1], s * m->normals[3 * i + 2]);
                glVertex3fv(m->positions + 3 * i);
                glEnd();
            }
            GLint n = glRenderMode(GL_RENDER);
            if (n != 8 * (end - start)) fail("feedback lost a vertex", NULL);
            for (long i = start; i < end; i++)
                for (int c = 0; c < 3; c++)
                    lit[6 * i + 3 * side + c] = buffer[8 * (i - start) + 4 + c];
        }
    if (!two_side)               /* one-sided lighting: a back face shows the front colour */
        for (long i = 0; i < v; i++) memcpy(lit + 6 * i + 3, lit + 6 * i, 3 * sizeof(float));
    glMatrixMode(GL_PROJECTION);
    glPopMatrix();
    glMatrixMode(GL_MODELVIEW);
    FILE *f = fopen(out, "wb");
    if (!f) fail("cannot write", out);
    fwrite(lit, sizeof(float), (size_t)v * 6, f);
    fclose(f);
    free(lit); free(vmat); free(buffer);
}

int main(int argc, char **argv) {
    if (argc < 3) fail("usage: draw_export EXPORT_DIR OUT.png [OUT-VERTICES.bin]", NULL);
    char path[MAX_LINE], line[MAX_LINE];
    snprintf(path, sizeof path, "%s/gl.txt", argv[1]);
    FILE *f = fopen(path, "r");
    if (!f) fail("cannot read", path);
    int vw = 0, vh = 0, ss = 1, nmat = 0, two_side = 0;
    float view[16];
    Material *mats = NULL;
    MeshData mesh = {0};
    OSMesaContext ctx = NULL;
    unsigned char *pixels = NULL;
    while (fgets(line, sizeof line, f)) {
        char name[64], a[64], b[64], c[64];
        float v[16];
        int i, used = 0;
        if (line[0] == '#' || sscanf(line, "%63s%n", name, &used) != 1) continue;
        const char *rest = line + used;
        if (!strcmp(name, "viewport")) {
            sscanf(rest, "%*d %*d %d %d", &vw, &vh);
            ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, NULL);
            pixels = malloc((size_t)vw * vh * 4);
            if (!ctx || !OSMesaMakeCurrent(ctx, pixels, GL_UNSIGNED_BYTE, vw, vh))
                fail("cannot make an OSMesa context", NULL);
            glViewport(0, 0, vw, vh);
            glEnable(GL_DEPTH_TEST);
            glDepthFunc(GL_LESS);
            glEnable(GL_LIGHTING);
        } else if (!ctx) {
            fail("gl.txt: the first call must be viewport", NULL);
        } else if (!strcmp(name, "supersample")) {
            sscanf(rest, "%d", &ss);
        } else if (!strcmp(name, "clear_color")) {
            floats(rest, v, 4);
            glClearColor(v[0], v[1], v[2], v[3]);
        } else if (!strcmp(name, "frustum") || !strcmp(name, "ortho")) {
            floats(rest, v, 6);
            glMatrixMode(GL_PROJECTION);
            glLoadIdentity();
            if (name[0] == 'f') glFrustum(v[0], v[1], v[2], v[3], v[4], v[5]);
            else glOrtho(v[0], v[1], v[2], v[3], v[4], v[5]);
            glMatrixMode(GL_MODELVIEW);
        } else if (!strcmp(name, "view")) {
            floats(rest, view, 16);
            glLoadMatrixf(view);
        } else if (!strcmp(name, "shade_model")) {
            sscanf(rest, "%63s", a);
            glShadeModel(strcmp(a, "flat") ? GL_SMOOTH : GL_FLAT);
        } else if (!strcmp(name, "cull")) {
            sscanf(rest, "%63s", a);
            if (strcmp(a, "none")) { glEnable(GL_CULL_FACE); glCullFace(side_enum(a)); }
        } else if (!strcmp(name, "front_face")) {
            glFrontFace(GL_CCW);
        } else if (!strcmp(name, "light_model_ambient")) {
            floats(rest, v, 4);
#ifdef MISTAKE_AMBIENT_MISSING
            v[0] = v[1] = v[2] = 0.0f;
#endif
            glLightModelfv(GL_LIGHT_MODEL_AMBIENT, v);
        } else if (!strcmp(name, "light_model_local_viewer")) {
            sscanf(rest, "%d", &i);
            glLightModeli(GL_LIGHT_MODEL_LOCAL_VIEWER, i);
        } else if (!strcmp(name, "light_model_two_side")) {
            sscanf(rest, "%d", &two_side);
            glLightModeli(GL_LIGHT_MODEL_TWO_SIDE, two_side);
        } else if (!strcmp(name, "light")) {
            if (sscanf(rest, "%d %63s%n", &i, a, &used) != 2) fail("gl.txt: bad light line", line);
            GLenum p = light_param(a);
            floats(rest + used, v, 4);
#ifdef MISTAKE_AMBIENT_MISSING
            if (p == GL_AMBIENT) v[0] = v[1] = v[2] = 0.0f;
#endif
            glEnable(GL_LIGHT0 + i);
            glLightfv(GL_LIGHT0 + i, p, v);      /* after the view: positions to eye space */
        } else if (!strcmp(name, "material")) {
            if (sscanf(rest, "%d %63s %63s%n", &i, a, b, &used) != 3) fail("gl.txt: bad material line", line);
            if (i >= nmat) {
                mats = realloc(mats, sizeof(Material) * (i + 1));
                memset(mats + nmat, 0, sizeof(Material) * (i + 1 - nmat));
                nmat = i + 1;
            }
            for (int k = 0; k < 5; k++)
                if (!strcmp(b, KEYS[k]))
                    floats(rest + used, strcmp(a, "back") ? mats[i].front[k] : mats[i].back[k], 4);
        } else if (!strcmp(name, "color_material")) {
            c[0] = 0;
            if (sscanf(rest, "%d %63s %63s", &i, a, c) < 2 || i >= nmat) fail("gl.txt: bad color_material line", line);
            if (strcmp(a, "none")) {
                mats[i].color_face = (int)side_enum(a);
                mats[i].color_mode = (int)mode_enum(c);
            }
        } else if (!strcmp(name, "mesh")) {
            if (sscanf(rest, "%63s %ld %ld %d", a, &mesh.vertices, &mesh.triangles, &mesh.has_colors) != 4)
                fail("gl.txt: bad mesh line", line);
            snprintf(path, sizeof path, "%s/%s", argv[1], a);
            read_mesh(path, &mesh);
        }
    }
    fclose(f);
    if (!ctx || !mesh.positions) fail("gl.txt: no viewport or no mesh", NULL);

    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    long current = -1;
    glBegin(GL_TRIANGLES);
    for (long t = 0; t < mesh.triangles; t++) {
        if ((long)mesh.materials[t] != current) {
            glEnd();
            current = mesh.materials[t];
            if (current >= nmat) fail("material slot out of range", NULL);
            apply_material(&mats[current], 0);
            glBegin(GL_TRIANGLES);
        }
        for (int k = 0; k < 3; k++) {
            uint32_t i = mesh.faces[3 * t + k];
            if (mesh.colors) glColor4fv(mesh.colors + 4 * i);
            glNormal3fv(mesh.normals + 3 * i);
            glVertex3fv(mesh.positions + 3 * i);
        }
    }
    glEnd();
    glFinish();

    /* the samples averaged into pixels (a box filter, as refshade's), row 0 at the top */
    int w = vw / ss, h = vh / ss;
    unsigned char *rgb = malloc((size_t)w * h * 3);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            for (int ch = 0; ch < 3; ch++) {
                double sum = 0;
                for (int sy = 0; sy < ss; sy++)
                    for (int sx = 0; sx < ss; sx++) {
                        int row = vh - 1 - (y * ss + sy);    /* OSMesa's row 0 is the bottom */
                        sum += pixels[((size_t)row * vw + x * ss + sx) * 4 + ch];
                    }
                rgb[((size_t)y * w + x) * 3 + ch] = (unsigned char)lround(sum / (ss * ss));
            }
    write_png(argv[2], rgb, w, h);
    if (argc > 3) lit_vertices(&mesh, mats, nmat, argv[3], view, two_side);
    OSMesaDestroyContext(ctx);
    return 0;
}
