"""What Blender makes of dmap's outputs, seen from inside Blender (tests/blender_test.sh
runs it; docs/blender.md is the user's side of it).

Headless, no GPU (the compositor step renders with Workbench, the volume renders
with Cycles on the CPU):

  blender -b --factory-startup --python-exit-code 1 --python tests/blender_check.py -- \
      --vdb ball.vdb --grid ball --mesh-out verts.npy [--corrected-out moved.npy] \
      [--default-threshold-out thr.npy] [--volume-out volume.json] [--renders] \
      [--density-vdb density.vdb] \
      --exr shot.exr [--exr-out channels.json] [--exr-pixels pixels.npz] \
      [--known-dropped CHANNEL,...] \
      --obj cube.obj --obj-out obj.npz

--vdb: imports the file as a Volume object (bpy.ops.object.volume_import, what File >
  Import > OpenVDB runs), checks the grid --grid is listed (FLOAT), puts a Volume to
  Mesh modifier (object the volume, grid --grid, threshold 0, resolution mode Grid,
  adaptivity 0) on an empty mesh object, evaluates the depsgraph and saves the
  evaluated mesh's world-space vertices (float64, N x 3) to --mesh-out.
  --corrected-out: the same after moving the Volume object by minus half a voxel on
  every axis (docs/blender.md's correction). --default-threshold-out: the vertices of
  a second modifier left at Blender's defaults but for the grid name.
  --volume-out: what Blender lists (grids, their types and index-to-object matrices,
  the modifier's defaults, vertex and face counts, the renders).
--renders: Cycles renders (CPU, 128^2, 4 samples, orthographic along -Z): the Volume as
  imported (no material), the Volume to Mesh object with Blender's default surface,
  the Volume with a volume material of density 1000 where the grid is negative, the
  last two again with the Volume moved by -h/2, and --density-vdb (a grid named
  "density") without a material; per render the alpha coverage, its pixel box and the
  alpha-weighted silhouette centroid in world x, y.
--exr: loads the EXR in the compositor (scene.node_tree, an Image node), lists the
  image's type and the node's output sockets, maps every channel of the file to the
  socket it arrived on, and writes each socket's pixels through a File Output node
  (float EXR), read back into --exr-pixels (arrays H x W x 4, top row first, keyed by
  socket name). Blender's own messages while reading the file go to the JSON. A
  channel that does not arrive is a failure unless it is in --known-dropped; a channel
  in --known-dropped that does arrive is a failure too (the list is out of date).
--obj: imports the OBJ with Blender's OBJ importer at its defaults
  (bpy.ops.wm.obj_import: forward -Z, up Y) and saves the world-space and mesh-space
  vertices and face centres and the object's rotation to --obj-out (.npz).

Exit status 0 when every check passed, 1 otherwise (sys.exit; a Python exception
exits 1 too, with --python-exit-code 1).
"""
import argparse
import json
import os
import sys
import tempfile

import bpy
import numpy as np

failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
        print("blender_check: FAIL:", what, flush=True)
    return ok


def args_after_dashes():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="blender_check.py")
    p.add_argument("--vdb")
    p.add_argument("--grid", default="surface")
    p.add_argument("--mesh-out")
    p.add_argument("--volume-out")
    p.add_argument("--renders", action="store_true")
    p.add_argument("--corrected-out")
    p.add_argument("--default-threshold-out")
    p.add_argument("--density-vdb")
    p.add_argument("--exr")
    p.add_argument("--exr-out")
    p.add_argument("--exr-pixels")
    p.add_argument("--known-dropped", default="")
    p.add_argument("--obj")
    p.add_argument("--obj-out")
    return p.parse_args(argv)


class CaptureStdout:
    """Blender's image reader reports channel problems with C printf on fd 1: keep them."""

    def __enter__(self):
        sys.stdout.flush()
        self.file = tempfile.TemporaryFile(mode="w+b")
        self.saved = os.dup(1)
        os.dup2(self.file.fileno(), 1)
        return self

    def __exit__(self, *exc):
        sys.stdout.flush()
        try:
            import ctypes
            ctypes.CDLL(None).fflush(None)
        except OSError:
            pass
        os.dup2(self.saved, 1)
        os.close(self.saved)
        self.file.seek(0)
        self.text = self.file.read().decode("utf-8", "replace")
        self.file.close()
        sys.stdout.write(self.text)
        return False


def world_vertices(obj, depsgraph, local=None):
    """The evaluated mesh's vertices in world space (N x 3, float64), its face centres,
    and its counts; local, a list, gets the mesh-space vertices and face centres."""
    ev = obj.evaluated_get(depsgraph)
    me = ev.to_mesh()
    co = np.empty(len(me.vertices) * 3, dtype=np.float64)
    me.vertices.foreach_get("co", co)
    centres = np.empty(len(me.polygons) * 3, dtype=np.float64)
    me.polygons.foreach_get("center", centres)
    co, centres = co.reshape(-1, 3), centres.reshape(-1, 3)
    if local is not None:
        local.extend([co.copy(), centres.copy()])
    m = np.array(ev.matrix_world, dtype=np.float64)
    counts = {"vertices": len(me.vertices), "faces": len(me.polygons)}
    ev.to_mesh_clear()
    return co @ m[:3, :3].T + m[:3, 3], centres @ m[:3, :3].T + m[:3, 3], counts


def import_volume(path):
    bpy.ops.object.volume_import(filepath=path, directory=os.path.dirname(path) + os.sep,
                                 files=[{"name": os.path.basename(path)}])
    vol = bpy.context.view_layer.objects.active
    check(vol is not None and vol.type == 'VOLUME', "volume_import made a Volume object: %r" % vol)
    return vol


def volume_to_mesh(vol, grid):
    me = bpy.data.meshes.new("dmap_v2m")
    obj = bpy.data.objects.new("dmap_v2m", me)
    bpy.context.scene.collection.objects.link(obj)
    mod = obj.modifiers.new("Volume to Mesh", 'VOLUME_TO_MESH')
    mod.object = vol
    mod.grid_name = grid
    mod.threshold = 0.0
    mod.resolution_mode = 'GRID'
    mod.adaptivity = 0.0
    return obj, mod


def voxel_size_of(grid_entry):
    m = grid_entry["matrix_object"]
    return [m[0][0], m[1][1], m[2][2]]


def do_volume(a):
    vol = import_volume(os.path.abspath(a.vdb))
    grids = vol.data.grids
    grids.load()
    listed = [{"name": g.name, "data_type": g.data_type, "channels": g.channels,
               "matrix_object": [list(r) for r in g.matrix_object]} for g in grids]
    check(grids.is_loaded and not grids.error_message, "grids loaded: %r" % grids.error_message)
    mine = [g for g in listed if g["name"] == a.grid]
    if not check(len(mine) == 1, "grid %r listed: %s" % (a.grid, [g["name"] for g in listed])):
        return
    check(mine[0]["data_type"] == 'FLOAT', "grid %s is FLOAT: %s" % (a.grid, mine[0]["data_type"]))
    check("density" not in [g["name"] for g in listed], "no grid named density")
    obj, mod = volume_to_mesh(vol, a.grid)
    dg = bpy.context.evaluated_depsgraph_get()
    verts, _, counts = world_vertices(obj, dg)
    check(counts["vertices"] > 100 and counts["faces"] > 100, "Volume to Mesh made a mesh: %s" % counts)
    np.save(a.mesh_out, verts)
    info = {"blender": bpy.app.version_string, "object": vol.name,
            "bpy_data_volumes_has_load": hasattr(bpy.data.volumes, "load"),
            "object_matrix_world": [list(r) for r in vol.matrix_world], "grids": listed,
            "modifier": {"grid_name": mod.grid_name, "threshold": mod.threshold,
                         "resolution_mode": mod.resolution_mode, "adaptivity": mod.adaptivity},
            "mesh": counts}
    # The modifier as Blender adds it (its defaults), then with only the grid named.
    dobj = bpy.data.objects.new("dmap_v2m_defaults", bpy.data.meshes.new("dmap_v2m_defaults"))
    bpy.context.scene.collection.objects.link(dobj)
    dmod = dobj.modifiers.new("Volume to Mesh", 'VOLUME_TO_MESH')
    dmod.object = vol
    info["modifier_defaults"] = {"grid_name": dmod.grid_name, "threshold": dmod.threshold,
                                 "resolution_mode": dmod.resolution_mode, "adaptivity": dmod.adaptivity}
    _, _, info["mesh_with_defaults"] = world_vertices(dobj, bpy.context.evaluated_depsgraph_get())
    dmod.grid_name = a.grid
    dverts, _, info["mesh_with_default_threshold"] = world_vertices(dobj, bpy.context.evaluated_depsgraph_get())
    if a.default_threshold_out:
        np.save(a.default_threshold_out, dverts)
    bpy.data.objects.remove(dobj)
    renders = {}
    if a.renders:
        renders.update(do_renders(vol, obj, a.grid, ""))
    # The workaround docs/blender.md gives: move the Volume object by minus half a
    # voxel along each axis; the mesh and the renders then sit where dmap put them.
    h = voxel_size_of(mine[0])
    vol.location = (-h[0] / 2, -h[1] / 2, -h[2] / 2)
    info["corrected_location"] = list(vol.location)
    if a.corrected_out:
        dg = bpy.context.evaluated_depsgraph_get()
        fixed, _, _ = world_vertices(obj, dg)
        np.save(a.corrected_out, fixed)
    if a.renders:
        renders.update(do_renders(vol, obj, a.grid, "moved_"))
        vol.location = (0.0, 0.0, 0.0)
        if a.density_vdb:
            fog = import_volume(os.path.abspath(a.density_vdb))
            fog.data.grids.load()
            info["density_grids"] = [g.name for g in fog.data.grids]
            for o in (vol, obj):
                o.hide_render = True
            fog.hide_render = False
            renders["density_grid_no_material"] = render_alpha(bpy.context.scene, "density")
        info["renders"] = renders
    if a.volume_out:
        with open(a.volume_out, "w") as f:
            json.dump(info, f, indent=1)
    print("blender_check: volume %s: grids %s; Volume to Mesh: %d vertices, %d faces"
          % (vol.name, [g["name"] for g in listed], counts["vertices"], counts["faces"]))


RENDER_RES = 128


def render_alpha(scene, tag):
    """Render to a float EXR; the alpha coverage, its pixel box and its alpha-weighted
    centroid in world x, y (the orthographic camera looks along -Z, unrotated)."""
    tmp = tempfile.mkdtemp(prefix="dmap_blender_")
    path = os.path.join(tmp, tag + ".exr")
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    w, h = img.size
    px = np.array(img.pixels[:], dtype=np.float64).reshape(h, w, 4)[::-1]
    bpy.data.images.remove(img)
    os.remove(path)
    os.rmdir(tmp)
    alpha = px[..., 3]
    cover = alpha > 0.5
    res = {"max_alpha": float(alpha.max()), "covered_pixels": int(cover.sum()), "box_px": None,
           "centroid_world_xy": None}
    if cover.any():
        ys, xs = np.nonzero(cover)
        res["box_px"] = [int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())]
    if alpha.sum() > 0:
        cam = scene.camera
        s = cam.data.ortho_scale
        xw = cam.location[0] + ((np.arange(w) + 0.5) / w - 0.5) * s
        yw = cam.location[1] + (0.5 - (np.arange(h) + 0.5) / h) * s * h / w
        total = float(alpha.sum())
        res["centroid_world_xy"] = [float((alpha.sum(0) * xw).sum() / total),
                                    float((alpha.sum(1) * yw).sum() / total)]
    return res


def setup_render_scene(vol):
    """Cycles on the CPU, 128^2, 4 samples, transparent film; an orthographic camera
    along -Z over the volume's box; no lights but the default world."""
    scene = bpy.context.scene
    if scene.get("dmap_render_ready"):
        return scene
    for o in list(scene.objects):
        if o.type in ('MESH', 'LIGHT') and o.name != "dmap_v2m":
            bpy.data.objects.remove(o)
    lo = np.array(vol.bound_box).min(0)
    hi = np.array(vol.bound_box).max(0)
    centre = (lo + hi) / 2
    extent = float((hi - lo).max()) * 1.25
    cam = scene.camera
    cam.data.type = 'ORTHO'
    cam.data.ortho_scale = extent
    cam.location = (centre[0], centre[1], hi[2] + extent)
    cam.rotation_euler = (0.0, 0.0, 0.0)
    cam.data.clip_end = 10 * extent
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = 4
    scene.cycles.use_denoising = False
    scene.cycles.volume_step_rate = 0.25
    scene.render.resolution_x = scene.render.resolution_y = RENDER_RES
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    scene.use_nodes = False
    scene["dmap_render_ready"] = True
    return scene


def level_set_material(grid):
    """A volume material that shows a level set: density 1000 where the grid is < 0."""
    mat = bpy.data.materials.get("dmap_level_set_volume")
    if mat:
        return mat
    mat = bpy.data.materials.new("dmap_level_set_volume")
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_name = grid
    less = nt.nodes.new("ShaderNodeMath")
    less.operation = 'LESS_THAN'
    less.inputs[1].default_value = 0.0
    mult = nt.nodes.new("ShaderNodeMath")
    mult.operation = 'MULTIPLY'
    mult.inputs[1].default_value = 1000.0
    vshader = nt.nodes.new("ShaderNodeVolumePrincipled")
    vshader.inputs["Density Attribute"].default_value = ""
    outn = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(attr.outputs["Fac"], less.inputs[0])
    nt.links.new(less.outputs[0], mult.inputs[0])
    nt.links.new(mult.outputs[0], vshader.inputs["Density"])
    nt.links.new(vshader.outputs[0], outn.inputs["Volume"])
    return mat


def do_renders(vol, mesh_obj, grid, prefix):
    """Tiny Cycles renders of what a Blender user sees of the level set."""
    scene = setup_render_scene(vol)
    out = {}
    if not prefix:
        cam = scene.camera
        out["camera"] = {"ortho_scale": cam.data.ortho_scale, "location": list(cam.location),
                         "resolution": RENDER_RES,
                         "world_units_per_pixel": cam.data.ortho_scale / RENDER_RES}
        vol.data.materials.clear()
        mesh_obj.hide_render, vol.hide_render = True, False
        out["volume_no_material"] = render_alpha(scene, "a")
    mesh_obj.hide_render, vol.hide_render = False, True
    out[prefix + "volume_to_mesh_default_surface"] = render_alpha(scene, "b")
    vol.data.materials.clear()
    vol.data.materials.append(level_set_material(grid))
    mesh_obj.hide_render, vol.hide_render = True, False
    out[prefix + "volume_material_density_where_negative"] = render_alpha(scene, "c")
    vol.data.materials.clear()
    return out


# Every channel dmap writes and the socket Blender is expected to give it. The value
# sockets are named by their pass; an RGBA socket carries R, G, B (and A).
EXPECTED = {"R": "Combined", "G": "Combined", "B": "Combined", "A": "Alpha",
            "Z": "Depth", "N.X": "N", "N.Y": "N", "N.Z": "N",
            "dmap_error.V": "dmap_error", "dmap_irregular.V": "dmap_irregular"}


def blender_socket_for(channel):
    """The socket Blender 3.4's multilayer reader (imb_exr_split_channel_name) files a
    channel under: one-letter names R G B A go to Combined, Z to Depth; otherwise the
    last dot token is the channel letter and the one before it the pass."""
    if channel in EXPECTED and EXPECTED[channel]:
        return EXPECTED[channel]
    parts = channel.split(".")
    return parts[-2] if len(parts) >= 2 else channel


def exr_attribute(path, wanted):
    """The value bytes of header attribute `wanted` of an EXR file (None if absent)."""
    with open(path, "rb") as f:
        data = f.read(1 << 16)
    assert data[:4] == b"\x76\x2f\x31\x01", "not an OpenEXR file"
    pos = 8
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode()
        tend = data.index(b"\0", end + 1)
        size = int.from_bytes(data[tend + 1:tend + 5], "little")
        if name == wanted:
            return data[tend + 5:tend + 5 + size]
        pos = tend + 5 + size
    return None


def exr_channels(path):
    """The channel names in an EXR header (the attribute 'channels', chlist)."""
    value = exr_attribute(path, "channels")
    chans, p = [], 0
    while value is not None and value[p] != 0:
        e = value.index(b"\0", p)
        chans.append(value[p:e].decode())
        p = e + 1 + 16
    return chans


def do_exr(a):
    path = os.path.abspath(a.exr)
    scene = bpy.context.scene
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.use_nodes = True
    nt = scene.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    with CaptureStdout() as cap:
        img = bpy.data.images.load(path)
        node = nt.nodes.new("CompositorNodeImage")
        node.image = img
        sockets = [{"name": s.name, "identifier": s.identifier, "type": s.type, "enabled": s.enabled}
                   for s in node.outputs]
    messages = [l for l in cap.text.splitlines() if l.strip()]
    file_channels = exr_channels(path)
    socket_names = [s["name"] for s in sockets if s["enabled"]]
    known = set(c for c in a.known_dropped.split(",") if c)
    arrived, dropped = {}, {}
    for ch in file_channels:
        sock = blender_socket_for(ch)
        if sock in socket_names:
            arrived[ch] = sock
        else:
            why = [m for m in messages if ch.split(".")[-1] in m]
            dropped[ch] = why or ["no socket %r" % sock]
    for ch in file_channels:
        if ch in dropped and ch not in known:
            check(False, "EXR channel %s did not arrive in the compositor: %s" % (ch, dropped[ch]))
        if ch in known and ch in arrived:
            check(False, "EXR channel %s is listed as known-dropped but arrived on socket %s"
                  % (ch, arrived[ch]))
    for ch in known:
        check(ch in file_channels, "known-dropped channel %s is in the file" % ch)
    check(img.type == 'MULTILAYER', "the EXR loads as a multilayer image: %s" % img.type)

    # Each socket's pixels, through the compositor, to float EXRs.
    w, h = exr_size(path)
    scene.render.resolution_x, scene.render.resolution_y = w, h
    scene.render.resolution_percentage = 100
    tmp = tempfile.mkdtemp(prefix="dmap_blender_exr_")
    comp = nt.nodes.new("CompositorNodeComposite")
    fo = nt.nodes.new("CompositorNodeOutputFile")
    fo.base_path = tmp
    fo.format.file_format = 'OPEN_EXR'
    fo.format.color_depth = '32'
    fo.format.color_mode = 'RGBA'
    fo.file_slots.clear()
    slot_of = {}
    for i, s in enumerate(node.outputs):
        if not s.enabled:
            continue
        slot = "socket%02d_" % i
        fo.file_slots.new(slot)
        nt.links.new(s, fo.inputs[len(slot_of)])
        slot_of[s.name] = slot
    nt.links.new(node.outputs[0], comp.inputs[0])
    bpy.ops.render.render()
    pixels = {}
    for name, slot in slot_of.items():
        files = [f for f in os.listdir(tmp) if f.startswith(slot)]
        if not check(len(files) == 1, "File Output wrote socket %s: %s" % (name, files)):
            continue
        out = bpy.data.images.load(os.path.join(tmp, files[0]))
        ow, oh = out.size
        px = np.array(out.pixels[:], dtype=np.float32).reshape(oh, ow, 4)[::-1]
        check((ow, oh) == (w, h), "socket %s image is %dx%d, the EXR %dx%d" % (name, ow, oh, w, h))
        pixels[name] = px
        bpy.data.images.remove(out)
        os.remove(os.path.join(tmp, files[0]))
    os.rmdir(tmp)
    if a.exr_pixels:
        np.savez(a.exr_pixels, **pixels)
    report = {"blender": bpy.app.version_string, "file": path, "file_channels": file_channels,
              "image": {"type": img.type, "file_format": img.file_format, "is_float": img.is_float},
              "node_has_layers": node.has_layers, "sockets": sockets, "arrived": arrived,
              "dropped": dropped, "known_dropped": sorted(known), "blender_messages": messages,
              "socket_stats": {k: {"min": v.reshape(-1, 4).min(0).tolist(),
                                   "max": v.reshape(-1, 4).max(0).tolist()} for k, v in pixels.items()}}
    if a.exr_out:
        with open(a.exr_out, "w") as f:
            json.dump(report, f, indent=1)
    print("blender_check: EXR %s: sockets %s; arrived %s; dropped %s"
          % (os.path.basename(path), socket_names, arrived, sorted(dropped)))


def exr_size(path):
    """dataWindow of an EXR header (box2i)."""
    value = exr_attribute(path, "dataWindow")
    if value is None:
        raise ValueError("no dataWindow in " + path)
    x0, y0, x1, y1 = (int.from_bytes(value[i:i + 4], "little", signed=True) for i in range(0, 16, 4))
    return x1 - x0 + 1, y1 - y0 + 1


def do_obj(a):
    before = set(bpy.data.objects)
    bpy.ops.wm.obj_import(filepath=os.path.abspath(a.obj))
    new = [o for o in bpy.data.objects if o not in before and o.type == 'MESH']
    if not check(len(new) == 1, "the OBJ importer made one mesh object: %s" % new):
        return
    dg = bpy.context.evaluated_depsgraph_get()
    local = []
    verts, centres, counts = world_vertices(new[0], dg, local)
    check(counts["vertices"] > 0 and counts["faces"] > 0, "the OBJ has vertices and faces: %s" % counts)
    np.savez(a.obj_out, world=np.vstack([verts, centres]), local=np.vstack(local),
             rotation_euler=np.array(new[0].rotation_euler), location=np.array(new[0].location))
    print("blender_check: OBJ %s: %d vertices, %d faces; object rotation %s"
          % (os.path.basename(a.obj), counts["vertices"], counts["faces"],
             tuple(round(x, 6) for x in new[0].rotation_euler)))


def main():
    a = args_after_dashes()
    if a.vdb:
        do_volume(a)
    if a.exr:
        do_exr(a)
    if a.obj:
        do_obj(a)
    if not (a.vdb or a.exr or a.obj):
        check(False, "nothing to do: give --vdb, --exr or --obj")
    print("blender_check: %s (%d failures)" % ("ok" if not failures else "FAILED", len(failures)), flush=True)
    sys.exit(1 if failures else 0)


try:
    main()
except SystemExit:
    raise
except BaseException:
    import traceback
    traceback.print_exc()
    sys.stdout.flush()
    sys.exit(1)
