#pragma once

#define PBDEFORM_VERSION "0.1.0"
