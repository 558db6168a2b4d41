/*
 * The interface between the generic FMI 2.0 layer (src/fmi2Functions.c) and a
 * model. A model provides config.h (identifier, GUID, value references, states,
 * ModelData) and model.c (variable table and equations); the FMI layer and the
 * solver (src/solver.c) reach it only through what is declared here.
 */
#ifndef FMU_MODEL_H
#define FMU_MODEL_H

#include <stddef.h>

#include "config.h"
#include "internal.h"

INTERNAL_BEGIN

typedef enum { T_REAL, T_BOOLEAN, T_INTEGER } VarType;
typedef enum { K_INPUT, K_PARAMETER, K_OUTPUT } VarKind;

typedef struct {
    unsigned vr;
    const char *name;
    VarType type;
    VarKind kind;
    size_t offset;     /* into ModelData */
    double min, max;   /* accepted range for inputs and parameters */
} VarInfo;

/* Error weights for the solver, per state (0: not error-controlled). */
extern const double model_error_weights[N_STATES];

extern const VarInfo model_variables[];
extern const size_t model_n_variables;

/* Error codes returned by the model functions (0 is success). */
enum { MODEL_OK = 0, MODEL_LOSS_OF_SYNC = 1, MODEL_BAD_PARAMETERS = 2 };

void model_set_defaults(ModelData *m);
/* Check parameters and start in the synchronized steady state of the inputs. */
int model_initialize(ModelData *m, char *msg, size_t len);
/* Discrete changes at a communication point t (FC connection, new ramps),
 * before a step. */
void model_event(ModelData *m, double t);
/* The first time in (t, t1) where the right-hand side has a kink the solver must
 * not step across (a ramp ends), or t1. */
double model_next_kink(const ModelData *m, double t, double t1);
/* State derivatives; the solver's right-hand side. */
int model_derivatives(void *m, double t, const double *s, double *ds);
/* Why the model cannot be evaluated at state s, or near it (the solver failed
 * at a neighbour, a difference quotient's); returns the model's error code at s
 * (0 if it can be evaluated there, msg then written or left as it was). */
int model_explain(const ModelData *m, double t, const double *s, char *msg, size_t len);
/* Algebraic outputs from the current states; explains a failure in msg. */
int model_outputs(ModelData *m, double t, char *msg, size_t len);

INTERNAL_END

#endif
