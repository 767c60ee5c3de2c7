# core/: algorithms on in-memory data, no file formats; one library per concept.
# base, grid, analytic and scene use NanoVDB and OpenVDB's header-only math but
# not libopenvdb (checked by the dmap_openvdb_free link below).
dmap_component(dmap_base core/base LINKS TBB::tbb PRIVATE_LINKS Imath::Imath)
dmap_component(dmap_grid core/grid DEPENDS dmap_base)
dmap_component(dmap_analytic core/analytic DEPENDS dmap_base)
dmap_component(dmap_scene core/scene DEPENDS dmap_analytic dmap_grid)
dmap_component(dmap_levelset core/levelset DEPENDS dmap_analytic dmap_grid LINKS OpenVDB::openvdb)
dmap_component(dmap_mesh core/mesh DEPENDS dmap_levelset)
dmap_component(dmap_mask core/mask DEPENDS dmap_mesh)
