"""The OBJ reader's two paths read every file alike.

Most files are parsed by NumPy, all ``v``, ``vn`` and ``f`` lines at once; a file that
path does not take is read line by line, the reader whose messages name the line. The
fast path must give exactly what the line-by-line reader gives (the same arrays, the same
warnings, the same error), and decline anything it cannot read exactly as that reader
does. These tests hold both to that on well-formed files, on exporters' habits, and on
files built to slip a malformed line past a check of totals.
"""

import warnings
from pathlib import Path

import numpy as np
import pytest

from refshade import RefshadeWarning
from refshade.meshfiles import MeshFileError, obj, read_mesh_file

SQUARE = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
NORMALS = "vn 0 0 1\nvn 0 0 2\nvn 0 1 1\nvn 1 0 1\n"
MTL = "newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\nKs 0.5 0.5 0.5\nNs 20\n"

WELL_FORMED = {
    "triangles": SQUARE + "f 1 2 3\nf 1 3 4\n",
    "quads and triangles": SQUARE + "v 2 0 0\nf 1 2 3 4\nf 2 5 3\nf 5 3 2\n",
    "v//vn": SQUARE + NORMALS + "f 1//1 2//2 3//3\nf 1//1 3//3 4//4\n",
    "v//vn, vn index = v index": SQUARE + NORMALS + "f 1//1 2//2 3//3\nf 1//1 3//3 4//4\n",
    "v//vn, other vn": SQUARE + NORMALS + "f 1//4 2//3 3//2\nf 1//1 3//3 4//1\n",
    "v/vt/vn": SQUARE + NORMALS + "vt 0 0\nvt 1 0\nf 1/1/1 2/2/2 3/1/3\nf 1/2/1 3/1/3 4/2/4\n",
    "v/vt": SQUARE + "vt 0 0\nvt 1 1\nf 1/1 2/2 3/1\nf 1/1 3/2 4/2\n",
    "negative": SQUARE + "f -4 -3 -2\nv 5 5 5\nf -5 -1 -2\n",
    "negative v//vn": SQUARE + NORMALS + "f -4//-1 -3//-2 -2//-3\n",
    "signs": SQUARE + "f +1 2 +3\nv -1.5e0 +2 .5\nf 1 3 5\n",
    "blocks of v and f": SQUARE + "f 1 2 3\nv 2 2 2\nv 3 3 2\nf 4 5 6\no b\nv 0 0 9\nf 6 7 1\n",
    "materials and groups": "mtllib m.mtl\n" + SQUARE + NORMALS
    + "usemtl red\ns 1\nf 1 2 3\ns off\nusemtl blue\nf 1 3 4\ns 2\nusemtl nothing\nf 4 2 1\n",
    "smoothing without vn": SQUARE + "s 1\nf 1 2 3\nf 1 3 4\ns 0\nf 1 2 4\n",
    "texture coordinates": SQUARE + "".join(f"vt 0.{k} 0.5\n" for k in range(9))
    + "  vt 0 0\nf 1/1 2/2 3/3\nvt 1 1\nf 1/4 3/5 4/6\n",
    "comments, blanks, names": "# by hand\n\n" + SQUARE + "# faces\ng one two\n   \nf 1 2 3\n\n"
    "o thing\nf 1 3 4\n# end",
    "tabs and trailing blanks": "v 0\t0 0 \nv 1 0\t0\nv 1  1 0\t\nf 1\t2  3 \nf 1 3 2\t\n",
    "colours": "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\nf 1 2 3\n",
    "w": "v 0 0 0 1\nv 1 0 0 1\nv 1 1 0 1\nf 1 2 3\n",
    "unknown and unused statements": SQUARE + "l 1 2\np 3\nusemap x\ncurv 0 1\nbevel on\n"
    "frob 1\nf 1 2 3\nfrob 2\n",
    "unicode names": SQUARE + "o caf\u00e9 \u540d\u524d\nusemtl \u00fcber\nf 1 2 3\n",
    "a backslash not at a line's end": "mtllib dir\\m.mtl\n" + SQUARE + "f 1 2 3\n",
    "no final newline": SQUARE + "f 1 2 3",
    "zero vt index": SQUARE + "f 1/0 2/0 3/0\n",
    "corners of two forms": SQUARE + "f 1/1 2 3\n",
    "v//vn beside v": SQUARE + NORMALS + "f 1//1 2//2 3\n",
    "slashes balanced across corners": SQUARE + NORMALS + "f 1/1 2/2/2 3\n",
    "v//vn beside v/vt/vn": SQUARE + NORMALS + "f 1//1 2/2/2 -1//-2\n",
    "objects of several forms": SQUARE + NORMALS + "vt 0 0\nf 1/1/1 2/1/2 3/1/3\nf 1//1 3//3 4//4\n"
    "f 1 2 4\nf 2/1 3/1 4/1\n",
    "zero-padded indices": SQUARE + NORMALS + "f 001//01 0002//2 +03//-0002\n",
    "many-digit indices": "v 0 0 0\n" * 12345 + "f 12345 1234 123\nf -12345 -1 -10000\n",
    "crlf": ("mtllib m.mtl\n" + SQUARE + NORMALS + "usemtl red\ns 1\nf 1//1 2//2 3//3\n"
             "usemtl blue\nf 1//1 3//3 4//4\nvt 0 0\nvt 1 1\n").replace("\n", "\r\n"),
}

DECLINED = {      # read by the line-by-line reader: the fast path must not take them
    "a comment after numbers": SQUARE + "f 1 2 3 # one\n",
    "a comment after a vertex": "v 0 0 0 # origin\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "a lone carriage return": SQUARE + "f 1 2 3\rf 1 3 4\n",
    "continuation, crlf": (SQUARE + "f 1 2 \\\n 3\n").replace("\n", "\r\n"),
    "continuation": SQUARE + "f 1 2 \\\n 3\n",
    "indented vertex": "  v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "tab after the key": "v\t0 0 0\nv 1 0 0\nv 0 1 0\nf\t1 2 3\n",
    "vertices with and without colours": "v 0 0 0 1 1 1\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "underscore in a number": "v 1_0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "slash without vt": SQUARE + "f 1/ 2/ 3/\n",
    "trailing slashes beside v//vn": SQUARE + NORMALS + "f 1//1 2/2/2 3//\n",
    "form feed": SQUARE + "f 1 2 3\x0c\nf 1 3 4\n",
    "an index of 19 digits": SQUARE + "f 0000000000000000001 2 3\n",    # over int64's 18 safe
    "non-ascii digits": SQUARE + "f 1 2 \u0663\n",         # Python's int() reads them
    # issue 36, item 17: whitespace after the backslash, as str.rstrip reads it
    "continuation, then U+001F": SQUARE + "g a \\\x1f\nb\nf 1 2 3\n",
    "continuation, then a no-break space": SQUARE + "g a \\\u00a0\nb\nf 1 2 3\n",
    "continuation before a comment": SQUARE + "g a \\ # more\nb\nf 1 2 3\n",
}

MALFORMED = {     # errors: the same message from both paths
    "a quad where triangles end": SQUARE + "f 1 2 3\nf 1 2 3 4 5\n",
    "five numbers after three": "v 0 0 0\nv 1 0 0 9 9\nv 0 1 0\nf 1 2 3\n",
    "five numbers": "v 0 0 0 9 9\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "a corner of four parts": SQUARE + NORMALS + "f 1/2/3/4 5/6 7/8/9\n",
    "slashes spread over corners": SQUARE + NORMALS + "f 1/1/1 2/2/2 3/3/3\nf 1 2 3 4 5 6\n"
    "f 1/2/ 3/4/ 4/1/\n",
    "a sign inside, an empty part beside": SQUARE + "vt 0 0\nvt 1 1\nvt 1 0\n"
    "f 1/1 2/2 3-1/3\nf 1/1 2/ 4/3\n",
    "a lone sign at the end": SQUARE + "vt 0 0\nf 2/1 3/1 1/-\n",
    "adjacent slashes in some corners": SQUARE + NORMALS + "f 1//1 2/2/2 //3\n",
    "two vn in one corner": SQUARE + NORMALS + "f 1//1//1 2 3\n",
    "a sign inside an index": SQUARE + "f 1 2 3-1\n",
    "a lone sign": SQUARE + "f 1 2 - 3\n",
    "a float index": SQUARE + "f 1 2 3.0\n",
    "index zero": SQUARE + "f 0 1 2\n",
    "vn index zero": SQUARE + NORMALS + "f 1//0 2//1 3//1\n",
    "past the end": SQUARE + "f 1 2 5\n",
    "normal past the end": SQUARE + NORMALS + "f 1//1 2//2 3//9\n",
    "before the first": SQUARE + "f -5 1 2\n",
    "a huge index": SQUARE + "f 1 2 99999999999999999999\n",
    "two corners": SQUARE + "f 1 2\nf 1 2 3\n",
    "an empty face": SQUARE + "f \nf 1 2 3\n",
    "an empty vertex": "v \n" + SQUARE + "f 1 2 3\n",
    "vn of two": SQUARE + "vn 0 1\nf 1//1 2//1 3//1\n",
    "too large": "v 1e400 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "not a number": "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "hex": "v 0x1p3 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "a bad group": SQUARE + "s smooth\nf 1 2 3\n",
    "no faces": SQUARE,
    "letters in a face": SQUARE + "f 1 2 three\n",
}


def read_both(tmp_path, text, monkeypatch):
    """What each path makes of ``text``: arrays or the error, and the warnings."""
    path = tmp_path / "t.obj"
    path.write_bytes(text.encode("utf-8"))
    (tmp_path / "m.mtl").write_text(MTL)
    results = []
    for careful in (False, True):
        with monkeypatch.context() as patch:
            if careful:
                patch.setattr(obj, "_parse_fast", lambda raw, statements: None)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", RefshadeWarning)
                try:
                    outcome = read_mesh_file(Path(path))
                except MeshFileError as exc:
                    outcome = str(exc)
        results.append((outcome, [str(w.message) for w in caught]))
    return results


def fast_path_takes(tmp_path, text):
    statements = obj._Statements(tmp_path / "t.obj", None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RefshadeWarning)
        return obj._parse_fast(text.encode("utf-8"), statements) is not None


def assert_same_mesh(fast, careful):
    for name in ("positions", "faces", "normals", "colors", "material_ids"):
        a, b = getattr(fast, name), getattr(careful, name)
        assert (a is None) == (b is None), name
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=name)    # exact: the same numbers parsed
    assert fast.materials == careful.materials and fast.faceted == careful.faceted


@pytest.mark.parametrize("name", WELL_FORMED)
def test_the_fast_path_reads_a_well_formed_file_as_the_careful_reader(tmp_path, monkeypatch, name):
    (fast, fast_warnings), (careful, careful_warnings) = read_both(tmp_path, WELL_FORMED[name], monkeypatch)
    assert fast_path_takes(tmp_path, WELL_FORMED[name])
    assert not isinstance(fast, str) and not isinstance(careful, str), (fast, careful)
    assert_same_mesh(fast, careful)
    assert fast_warnings == careful_warnings


@pytest.mark.parametrize("name", DECLINED)
def test_what_the_fast_path_cannot_read_exactly_goes_to_the_careful_reader(tmp_path, monkeypatch,
                                                                           name):
    (fast, fast_warnings), (careful, careful_warnings) = read_both(tmp_path, DECLINED[name], monkeypatch)
    assert not fast_path_takes(tmp_path, DECLINED[name])
    assert not isinstance(careful, str), careful
    assert_same_mesh(fast, careful)
    assert fast_warnings == careful_warnings


@pytest.mark.parametrize("name", MALFORMED)
def test_a_malformed_file_gets_the_careful_reader_s_error_naming_its_line(tmp_path, monkeypatch, name):
    (fast, _), (careful, _) = read_both(tmp_path, MALFORMED[name], monkeypatch)
    assert isinstance(careful, str) and careful.startswith(str(tmp_path / "t.obj")), careful
    assert fast == careful


def test_a_mixed_polygon_file_keeps_every_corner(tmp_path):
    """A quad after triangles is a quad (two triangles), never cut to the first's size."""
    (tmp_path / "t.obj").write_text(SQUARE + "v 2 0 0\nf 1 2 5\nf 1 2 3 4\n")
    mesh = read_mesh_file(tmp_path / "t.obj")
    corners = mesh.positions[mesh.faces].reshape(-1, 3, 3)
    np.testing.assert_array_equal(corners[1:, :, :2], [[[0, 0], [1, 0], [1, 1]],
                                                       [[0, 0], [1, 1], [0, 1]]])


def test_the_mtl_libraries_a_file_names_are_found_without_the_careful_reader(tmp_path):
    (tmp_path / "m.mtl").write_text(MTL)
    (tmp_path / "n.mtl").write_text(MTL)
    text = SQUARE + "# mtllib not.mtl\nmtllib m.mtl\nf 1 2 3\nmtllib n.mtl m.mtl missing.mtl\n"
    (tmp_path / "t.obj").write_text(text)
    assert obj.mtl_libraries(tmp_path / "t.obj", None) == [tmp_path / "m.mtl", tmp_path / "n.mtl"]
    (tmp_path / "t.obj").write_text(text.replace("\n", "\r\n"))
    assert obj.mtl_libraries(tmp_path / "t.obj", None) == [tmp_path / "m.mtl", tmp_path / "n.mtl"]


def test_vertices_paired_with_the_normal_of_their_own_index_are_merged_as_any_others(tmp_path):
    """``f i//i`` (as most exporters write) takes a shortcut past the vertex merge; the same
    mesh whose normals are listed in another order takes the merge: the two agree."""
    normals = ["0 0 1", "0 0.5 1", "0.5 0 1", "1 1 1"]
    faces = [(1, 2, 3), (1, 3, 4)]
    (tmp_path / "own.obj").write_text(SQUARE + "".join(f"vn {n}\n" for n in normals) + "".join(
        "f " + " ".join(f"{i}//{i}" for i in face) + "\n" for face in faces))
    (tmp_path / "other.obj").write_text(SQUARE + "".join(f"vn {n}\n" for n in normals[::-1]) + "".join(
        "f " + " ".join(f"{i}//{5 - i}" for i in face) + "\n" for face in faces))
    assert_same_mesh(read_mesh_file(tmp_path / "own.obj"), read_mesh_file(tmp_path / "other.obj"))
    mesh = read_mesh_file(tmp_path / "own.obj")
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, rtol=1e-15)


def test_a_byte_order_mark_is_not_part_of_the_first_statement(tmp_path, monkeypatch):
    """Some Windows tools write a UTF-8 BOM first: the OBJ and its MTL read as without it."""
    text = "mtllib m.mtl\n" + SQUARE + "usemtl blue\nf 1 2 3\n"
    (tmp_path / "plain.obj").write_text(text)
    (tmp_path / "t.obj").write_bytes(b"\xef\xbb\xbf" + text.encode())
    (tmp_path / "m.mtl").write_bytes(b"\xef\xbb\xbf" + MTL.encode())
    with warnings.catch_warnings():
        warnings.simplefilter("error", RefshadeWarning)
        with_mark = read_mesh_file(tmp_path / "t.obj")
    assert_same_mesh(with_mark, read_mesh_file(tmp_path / "plain.obj"))
    assert with_mark.materials[1].specular[:3] == (0.5, 0.5, 0.5)


WHITESPACE = [" ", "\t", "\x1f", "\u00a0", "  "]
STATEMENTS = ["v 0 0 0", "v 1 0 0", "v 0 1 0", "vn 0 0 1", "f 1 2 3", "f 1//1 2//1 3//1",
              "g a", "s 1", "o thing", "f 3 2 1", "# note"]


@pytest.mark.parametrize("seed", range(3))
def test_random_files_with_odd_whitespace_read_alike_through_both_readers(tmp_path_factory, seed):
    """A property test (hypothesis): any file built of OBJ statements, joined by any
    whitespace, with continuations and comments anywhere, reads through the fast path as
    through the line-by-line reader: the same arrays, warnings and errors."""
    hypothesis = pytest.importorskip("hypothesis")
    st = hypothesis.strategies

    line = st.tuples(st.sampled_from(STATEMENTS), st.sampled_from(WHITESPACE),
                     st.sampled_from(["", "\\", " \\", "\\\x1f", "\\\u00a0", " # c"]))

    @hypothesis.settings(max_examples=60, deadline=None, derandomize=True, database=None,
                         suppress_health_check=list(hypothesis.HealthCheck))
    @hypothesis.seed(seed)
    @hypothesis.given(st.lists(line, min_size=1, max_size=12))
    def agree(lines):
        text = SQUARE + "".join(f"{words.replace(' ', gap)}{end}\n" for words, gap, end in lines) \
            + "f 1 2 3\n"
        folder = tmp_path_factory.mktemp("obj")
        with pytest.MonkeyPatch.context() as patch:
            (fast, fast_said), (careful, careful_said) = read_both(folder, text, patch)
        if isinstance(careful, str):
            assert fast == careful, text
        else:
            assert not isinstance(fast, str), (fast, text)
            assert_same_mesh(fast, careful)
        assert fast_said == careful_said, text

    agree()


@pytest.mark.parametrize("name", [*WELL_FORMED, *DECLINED])
def test_the_fast_path_raises_no_warning_of_any_kind(tmp_path, name):
    """Issue 35: the face numbers are parsed without a warning silenced (every warning an
    error here): a file the fast path reads, or one it declines, is read without one."""
    text = {**WELL_FORMED, **DECLINED}[name]
    statements = obj._Statements(tmp_path / "t.obj", None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RefshadeWarning)     # the file's own: said by design
        warnings.simplefilter("error", DeprecationWarning)
        warnings.filterwarnings("error", category=RuntimeWarning)
        obj._parse_fast(text.encode("utf-8"), statements)
