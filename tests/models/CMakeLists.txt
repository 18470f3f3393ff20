# Procedural models (mug, animal, ribbed panel, figure, duck) for tests and benchmarks.
add_library(pbdeform_test_models STATIC models.cpp)
target_compile_options(pbdeform_test_models PRIVATE ${PBDEFORM_WARNINGS} ${PBDEFORM_FP_FLAGS})
target_link_libraries(pbdeform_test_models PUBLIC pbdeform)
target_include_directories(pbdeform_test_models PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
