// march.h: the ray marcher over one NanoVDB level-set grid (float, Fp16, Fp8).
// Internal to the renderer; templated on the NanoVDB build type so the hot loop
// decodes each encoding inline.
//
// The ray is p(t) = o + t * d in index space (voxel centres at integers; t is the
// world distance along the unit world ray, shared by every object). A crossing of
// the trilinear field can only lie in a cell whose 8 corners do not all share the
// ray's sign s0; MarchAccel (march/accel.h) records which cells and 8^3 blocks have
// such corners, per ray sign. The march, from the start depth (start_depth.h):
//  0. next to the surface (nearStep, nearCells): distance steps, then one cell DDA
//     across leaves found with the accessor, solving the cells whose bit is set;
//     after kNearCells cells without a hit, or in a tile, the full march below;
//  1. above the lower nodes (root and upper tiles): a tile value at least
//     kMinLeapValueVoxels from zero with the ray's sign is leapt to the exit of
//     the tile's box (its corners within sqrt(3) voxels keep that sign);
//  2. in a lower node: a DDA over its 16^3 slots tests one bit per 8^3 block;
//     a slot at slot distance k leaps the clear box of slots around it;
//  3. in a slot that is not clear: distance steps, then a DDA over the block's
//     8^3 cells testing one bit per cell. A distance step (safeStep): the stored
//     dv at a lattice point v is a true distance, so the trilinear field (a convex
//     combination of corner values each >= |dv| - |corner - v|) keeps its sign in
//     the ball of radius sqrt(dv^2 - 3/4) around v; the ray advances to where it
//     leaves that ball (less the encoding's error);
//  4. a cell whose bit is set gets its 8 corners fetched and the exact cubic of
//     the trilinear field along the ray; a Lipschitz bound rejects cells the
//     field cannot cross; otherwise the cubic is split at its extrema and the
//     first bracket refined by safeguarded Newton to kRootToleranceVoxels.
// Thin features (a 1-voxel plate) cannot be stepped over: every cell with a
// corner of the other sign that the ray passes through is solved.
// Lazily decoded leaves (core/lazy_leaves.h, float grids from the direct .vdb
// reader): MarchAccel takes their signs; the marcher makes every leaf it looks up
// ready (CellFetcher::ready, probe) and reads values through nodeOf / nodeAt.
//
// The parts, each included by the next:
//   march/basics.h      tolerances, MarchHit, ray-box arithmetic
//   march/accel.h       MarchAccel: cell masks, slot distances, start boxes
//   march/cell_solve.h  trilinear, the cubic along the ray, firstRoot
//   march/dda.h         the DDA every level walks with
//   march/fetch.h       CellFetcher: cell corners, gathers, the normal stencil
//   march/trace.h       NoTrace / StreamTrace, the debug-pixel policy
//   march/marcher.h     Marcher: the walk of one ray
#pragma once

#include "render/march/marcher.h"
