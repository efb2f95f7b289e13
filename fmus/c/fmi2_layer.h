/*
 * fmi2_layer.h -- generic FMI 2.0 co-simulation layer shared by the C model FMUs of this project.
 *
 * fmi2_layer.c implements every fmi2* function of the FMI 2.0 co-simulation interface once, over the
 * standard-neutral instance of fmu_model.h/fmu_model.c (life cycle, state machine, logging, memory),
 * which fmi3_layer.c shares.  A model provides config.h (the MODEL_GUID string and a ModelData struct)
 * and a model.c that includes fmu_model.h only: model.c writes model_exit_initialization and
 * model_do_step, fmu_variables.c provides the other model_* functions of fmu_model.h from the generated
 * variable table unless config.h says the model brings its own (fmu_variables.h, docs/c-layer.md).
 * The layer never looks inside ModelData.  It lives once in fmus/c/ and is shipped unchanged into
 * every C FMU's sources/ by fmus/c_fmu.py (the Modelica Reference-FMUs layout).
 */
#ifndef FMI2_LAYER_H
#define FMI2_LAYER_H

#include "fmi2Functions.h"
#include "fmu_model.h"

#endif /* FMI2_LAYER_H */
