/*
 * geomask: deform an image plane onto a 3D surface, guided by constraints and geodesic
 * distances (SPEC.md). The umbrella header of the engine library; the server and the CLI
 * include only this (or the module headers it lists).
 */
#ifndef GM_GEOMASK_H
#define GM_GEOMASK_H

#include "alloc.h"
#include "progress.h"
#include "sink.h"
#include "status.h"
#include "system.h"

#endif
