/*
 * fmi3_layer.h -- generic FMI 3.0 co-simulation layer shared by the C model FMUs of this project.
 *
 * fmi3_layer.c implements every fmi3* function once, over the same standard-neutral instance as the
 * FMI 2.0 layer (fmu_model.h/fmu_model.c), so every model.c builds as an FMI 3.0 FMU unchanged.
 * fmi3_types.h is generated per FMU by fmus/model_description3.py (which variables are Int64).
 */
#ifndef FMI3_LAYER_H
#define FMI3_LAYER_H

#include "fmi3Functions.h"
#include "fmu_model.h"
#include "fmi3_types.h"

#endif /* FMI3_LAYER_H */
