// Shared set-ups for solver tests.
#pragma once
