// Boost.Odeint, included once for the engine and its tests.
//
// odeint's steppers copy their (not yet sized) temporaries when a controlled stepper is built;
// GCC 12 flags that copy as use of uninitialised members. It is harmless: they are resized
// and written before any read.
#pragma once

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <boost/numeric/odeint.hpp>
#pragma GCC diagnostic pop
