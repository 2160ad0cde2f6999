# Writes INPUT as a C++ raw string constant kHeliIdlText into OUTPUT.
file(READ ${INPUT} text)
file(WRITE ${OUTPUT} "// Generated from idl/heli.idl; do not edit.\n#pragma once\nstatic const char* const kHeliIdlText = R\"heli_idl(${text})heli_idl\";\n")
