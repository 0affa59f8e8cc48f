// Moved to the public tree, miso/nn/losses_task.hpp (miso/register_task.hpp instantiates it for a
// user's task); this path is kept for tests/cuda/loss_test.cpp.
#pragma once

#include "miso/nn/losses_task.hpp"
