openapi: 3.1.0
info:
  title: Knotwork
  description: "Knotwork's own NURBS kernel and CAD exchange over HTTP.\n\n* **Kernel** (synchronous): evaluate, interpolate\
    \ and approximate curves, exact circles and arcs,\n  knot insertion, surfaces of revolution, tessellation.\n* **Models**:\
    \ store geometry (content-addressed ids), export it as STEP, IGES, BREP, STL, OBJ, PLY,\n  glTF (GLB), 3MF, AMF, VRML;\
    \ exports are cached.\n* **Conversions** (asynchronous jobs): upload a STEP/IGES/BREP/STL/... file, poll the job, download\
    \ the result.\n\nErrors are `{\"error\": {\"code\", \"message\", \"field\"}}`; `field` names the request field at fault.\n\
    When the server has an API key, send it as `X-API-Key` (every API route but `/healthz`; the\nplayground's page and static\
    \ files load without it and the page asks for the key).\n"
  version: 0.1.0
paths:
  /healthz:
    get:
      tags:
      - health
      summary: Liveness and versions
      description: Status, versions and the worker pool; ``degraded`` while started workers are all down (or starting).
      operationId: health
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/HealthResponse'
  /metrics:
    get:
      tags:
      - health
      summary: Prometheus metrics
      description: Requests and latency by route, jobs by status, worker pool state and restarts, export cache hits.
      operationId: metrics
      responses:
        '200':
          description: Prometheus text exposition format 0.0.4.
          content:
            text/plain:
              schema:
                type: string
      security:
      - ApiKey: []
      - {}
  /v1/curves/evaluate:
    post:
      tags:
      - curves
      summary: Points and derivatives of a curve
      description: The curve's points (and derivatives up to ``derivatives``, exact for NURBS) at the parameters.
      operationId: evaluateCurve
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/EvaluateCurveRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/EvaluateCurveResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/curves/interpolate:
    post:
      tags:
      - curves
      summary: The B-spline through the points
      description: 'Global interpolation (The NURBS Book A9.1); ``closed`` gives a periodic curve.


        ``parameters`` and ``knots`` take the place of the computed ones (scipy''s ``make_interp_spline(x, y,

        t=...)``), checked against each other (Schoenberg-Whitney); ``end_condition`` gives natural or

        not-a-knot cubics.'
      operationId: interpolateCurve
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/InterpolateRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/InterpolateResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/curves/approximate:
    post:
      tags:
      - curves
      summary: Least-squares B-spline fit
      description: 'Least squares with both end points fixed (The NURBS Book A9.7).


        ``max_error`` is measured at the data''s parameters, ``max_deviation`` bounds the curve between

        them too. A fit whose system is ill-conditioned (more control points than the parameters

        determine) is refused: 422, code ``ill_conditioned``, field ``n_control``.'
      operationId: approximateCurve
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ApproximateRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ApproximateResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/curves/circle:
    post:
      tags:
      - curves
      summary: An exact NURBS circle
      description: The 9-point rational quadratic circle (The NURBS Book 7.3).
      operationId: makeCircle
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CircleRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CurveResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/curves/arc:
    post:
      tags:
      - curves
      summary: An exact NURBS arc
      description: A circular arc with as few rational quadratic pieces as A7.1 needs; angles in radians.
      operationId: makeArc
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ArcRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CurveResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/curves/insert-knot:
    post:
      tags:
      - curves
      summary: Insert a knot (shape unchanged)
      description: 'Boehm''s knot insertion (The NURBS Book A5.1): the same curve with ``t`` inserted ``times`` times.'
      operationId: insertKnot
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/InsertKnotRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CurveResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/curves/join-bezier:
    post:
      tags:
      - curves
      summary: One B-spline from Bezier pieces
      description: Consecutive Bezier pieces of one degree joined with interior knots of multiplicity ``degree``.
      operationId: joinBezier
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/JoinBezierRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CurveResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/curves/split:
    post:
      tags:
      - curves
      summary: Split a curve at a parameter
      description: 'Two curves on ``[start, t]`` and ``[t, end]`` that together are the curve (knot insertion to full

        multiplicity, The NURBS Book 5.3).'
      operationId: splitCurve
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/SplitCurveRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SplitCurveResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/curves/remove-knot:
    post:
      tags:
      - curves
      summary: Remove a knot (within a tolerance)
      description: 'Tiller''s knot removal (The NURBS Book A5.8): the knot ``t`` removed ``times`` times if the curve then

        stays within ``tolerance``. A knot that cannot be removed (not a knot, ``times`` above its

        multiplicity, or the shape would move more than ``tolerance``) is a 422 with code ``knot_not_removable``.'
      operationId: removeKnot
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/RemoveKnotRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CurveResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/curves/length:
    post:
      tags:
      - curves
      summary: Arc length of a curve or a range, and parameters at given lengths
      description: '``integral |C''(t)| dt`` over ``[start, end]`` by adaptive Gauss-Kronrod quadrature to ``tolerance``

        (relative); with ``lengths``, the parameters where the arc length from ``start`` reaches each

        (Newton''s method safeguarded by bisection).'
      operationId: curveLength
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CurveLengthRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CurveLengthResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/surfaces/revolve:
    post:
      tags:
      - surfaces
      summary: Surface of revolution (exact NURBS)
      description: 'Sweep ``profile`` by ``angle`` radians about the axis (The NURBS Book A8.1): a circle gives a torus.'
      operationId: revolveProfile
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/RevolveRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SurfaceResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/surfaces/evaluate:
    post:
      tags:
      - surfaces
      summary: Points and partial derivatives of a surface
      description: '``S(u, v)`` at scattered ``[u, v]`` pairs or on an evenly spaced grid, with partial derivatives.'
      operationId: evaluateSurface
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/EvaluateSurfaceRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/EvaluateSurfaceResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/surfaces/insert-knot:
    post:
      tags:
      - surfaces
      summary: Insert a knot in u or v (shape unchanged)
      description: Boehm's knot insertion on every row of the net across ``direction`` (The NURBS Book A5.3).
      operationId: insertSurfaceKnot
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/SurfaceKnotRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SurfaceResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/surfaces/split:
    post:
      tags:
      - surfaces
      summary: Split a surface at a parameter of u or v
      description: 'Two surfaces on ``[start, t]`` and ``[t, end]`` of ``direction`` that together are the surface

        (the curve split on every row; OpenCascade''s ``Geom_BSplineSurface::Segment`` on either side).'
      operationId: splitSurface
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/SplitSurfaceRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SplitSurfaceResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/surfaces/remove-knot:
    post:
      tags:
      - surfaces
      summary: Remove a knot of u or v (within a tolerance)
      description: 'Knot removal (The NURBS Book A5.8) on every row of the net across ``direction``: done only if every

        row, and so the surface, stays within ``tolerance``; a knot that cannot be removed is a 422 with code

        ``knot_not_removable`` (as for curves).'
      operationId: removeSurfaceKnot
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/RemoveSurfaceKnotRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SurfaceResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/surfaces/isocurve:
    post:
      tags:
      - surfaces
      summary: An iso-parametric curve of a surface and its arc length
      description: 'The exact curve where ``direction`` is held at ``t``, its arc length over ``[start, end]`` (adaptive

        Gauss-Kronrod to ``tolerance``) and, with ``lengths``, the curve parameters where they are reached.'
      operationId: surfaceIsocurve
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/IsocurveRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/IsocurveResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/tessellate:
    post:
      tags:
      - kernel
      summary: Triangulate surfaces within a tolerance
      description: A watertight-per-face triangle mesh within ``tolerance`` of each surface (Knotwork's tessellator).
      operationId: tessellate
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/TessellateRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MeshResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/verify:
    post:
      tags:
      - kernel
      summary: Cross-check geometry against OpenCascade
      description: 'Knotwork and OpenCascade evaluate the same geometry at ``samples`` parameters; the report compares them.


        Runs in a worker process (OpenCascade).'
      operationId: verify
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/VerifyRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/VerifyResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '502':
          description: The worker process crashed on this input.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '503':
          description: All workers are busy and the queue is full; retry later.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '504':
          description: The work did not finish within its time limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/models:
    post:
      tags:
      - models
      summary: Store geometry as a model
      description: 'Validate kernel geometry and store it; the id is its content digest (posting it again gives the same id).


        The report holds the counts, the control net''s box, and what the kernel finds without

        OpenCascade: whether the faces close (their boundary curves pair up exactly), the volume of

        the closed shells, area, centroid and the exact bounding box (see ``service/reports.py``).'
      operationId: createModel
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CreateModelRequest'
        required: true
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelResponse'
        '404':
          description: No such resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/models/{model_id}:
    get:
      tags:
      - models
      summary: A model's summary
      description: 'The model''s summary and report, and its document: the tree of nodes (local transforms, colours,

        layers, part references) over its parts (each with its own report). No B-rep is read to answer.'
      operationId: getModel
      parameters:
      - name: model_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{64}$
          description: sha256 hex digest of the model.
          title: Model Id
        description: sha256 hex digest of the model.
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelResponse'
        '404':
          description: No such resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
    delete:
      tags:
      - models
      summary: Delete a model and its exports
      operationId: deleteModel
      parameters:
      - name: model_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{64}$
          description: sha256 hex digest of the model.
          title: Model Id
        description: sha256 hex digest of the model.
      responses:
        '204':
          description: Successful Response
        '404':
          description: No such resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/models/{model_id}/geometry:
    get:
      tags:
      - models
      summary: A model's kernel JSON
      operationId: getModelGeometry
      parameters:
      - name: model_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{64}$
          description: sha256 hex digest of the model.
          title: Model Id
        description: sha256 hex digest of the model.
      responses:
        '200':
          description: The model as its document JSON (nodes and parts, version 1); an imported B-rep part becomes a kernel
            body (trimmed NURBS faces sharing edges), or untrimmed NURBS patches with a warning when one of its faces cannot
            be converted.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/DocumentSchema'
        '404':
          description: No such resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '502':
          description: The worker process crashed on this input.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '503':
          description: All workers are busy and the queue is full; retry later.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '504':
          description: The work did not finish within its time limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/models/{model_id}/export/{format}:
    get:
      tags:
      - exports
      summary: Download a model as STEP, IGES, BREP, STL, glTF...
      description: 'The model in ``format``; options that the format does not use are ignored (and do not split the cache).


        Except ``compression``: ``draco`` is for GLB only, and 422 for another format (a file asked for

        compressed and served uncompressed would be a silent surprise).


        ``node`` exports one sub-assembly or part instance of the document alone, placed where it sits in

        the whole (:meth:`service.model.Model.subtree`); the file is named after the node.'
      operationId: exportModel
      parameters:
      - name: model_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{64}$
          description: sha256 hex digest of the model.
          title: Model Id
        description: sha256 hex digest of the model.
      - name: format
        in: path
        required: true
        schema:
          enum:
          - step
          - iges
          - brep
          - stl
          - obj
          - ply
          - glb
          - 3mf
          - amf
          - wrl
          - json
          type: string
          title: Format
      - name: schema
        in: query
        required: false
        schema:
          enum:
          - AP203
          - AP214
          - AP242
          type: string
          description: STEP application protocol.
          default: AP214
          title: Schema
        description: STEP application protocol.
      - name: unit
        in: query
        required: false
        schema:
          enum:
          - mm
          - cm
          - m
          - inch
          type: string
          description: Length unit written to STEP / IGES.
          default: mm
          title: Unit
        description: Length unit written to STEP / IGES.
      - name: iges_mode
        in: query
        required: false
        schema:
          enum:
          - faces
          - brep
          type: string
          description: 'IGES: trimmed faces (144) or B-rep solids (186).'
          default: faces
          title: Iges Mode
        description: 'IGES: trimmed faces (144) or B-rep solids (186).'
      - name: tolerance
        in: query
        required: false
        schema:
          type: number
          exclusiveMinimum: 0
          description: 'Mesh formats: largest distance from the surface.'
          default: 0.01
          title: Tolerance
        description: 'Mesh formats: largest distance from the surface.'
      - name: relative
        in: query
        required: false
        schema:
          type: boolean
          description: 'Mesh formats: tolerance as a fraction of the model''s bounding-box diagonal.'
          default: false
          title: Relative
        description: 'Mesh formats: tolerance as a fraction of the model''s bounding-box diagonal.'
      - name: angular_tolerance
        in: query
        required: false
        schema:
          type: number
          exclusiveMinimum: 0
          description: 'Mesh formats: radians between neighbouring normals.'
          default: 0.5
          title: Angular Tolerance
        description: 'Mesh formats: radians between neighbouring normals.'
      - name: ascii
        in: query
        required: false
        schema:
          type: boolean
          description: 'STL / PLY: text instead of binary.'
          default: false
          title: Ascii
        description: 'STL / PLY: text instead of binary.'
      - name: mesher
        in: query
        required: false
        schema:
          enum:
          - knotwork
          - occ
          type: string
          description: 'Mesh formats: Knotwork''s tessellator (imported B-reps too: trimmed faces, watertight, a face it cannot
            mesh filled from BRepMesh and listed in the report''s fallback_faces) or OpenCascade''s BRepMesh.'
          default: knotwork
          title: Mesher
        description: 'Mesh formats: Knotwork''s tessellator (imported B-reps too: trimmed faces, watertight, a face it cannot
          mesh filled from BRepMesh and listed in the report''s fallback_faces) or OpenCascade''s BRepMesh.'
      - name: compression
        in: query
        required: false
        schema:
          enum:
          - none
          - draco
          type: string
          description: 'GLB only (422 for another format): draco writes Draco-compressed primitives (KHR_draco_mesh_compression,
            required by the file), positions quantized so each vertex moves by at most a tenth of the tolerance (the bound
            is added to the report''s deviation; report.compression says how). Never by default: a viewer needs a Draco decoder.'
          default: none
          title: Compression
        description: 'GLB only (422 for another format): draco writes Draco-compressed primitives (KHR_draco_mesh_compression,
          required by the file), positions quantized so each vertex moves by at most a tenth of the tolerance (the bound is
          added to the report''s deviation; report.compression says how). Never by default: a viewer needs a Draco decoder.'
      - name: node
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9_.:-]{1,64}$
          - type: 'null'
          description: Export only this node's subtree (a sub-assembly or one part instance), placed where it sits in the
            whole document; 404 for a node the model does not have.
          title: Node
        description: Export only this node's subtree (a sub-assembly or one part instance), placed where it sits in the whole
          document; 404 for a node the model does not have.
      - name: timestamp
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 40
          - type: 'null'
          description: 'STEP, IGES, 3MF: the time stamp written in the file (ISO 8601 local date-time such as 2024-01-01T00:00:00)
            for byte-reproducible output; the export''s own time by default.'
          title: Timestamp
        description: 'STEP, IGES, 3MF: the time stamp written in the file (ISO 8601 local date-time such as 2024-01-01T00:00:00)
          for byte-reproducible output; the export''s own time by default.'
      responses:
        '200':
          description: The file, as an attachment; an OBJ with colours comes as a ZIP of model.obj and model.mtl (named <model>.obj.zip).
          content:
            model/step:
              schema:
                type: string
                format: binary
            model/iges:
              schema:
                type: string
                format: binary
            application/vnd.opencascade.brep:
              schema:
                type: string
                format: binary
            model/stl:
              schema:
                type: string
                format: binary
            model/obj:
              schema:
                type: string
                format: binary
            application/x-ply:
              schema:
                type: string
                format: binary
            model/gltf-binary:
              schema:
                type: string
                format: binary
            model/3mf:
              schema:
                type: string
                format: binary
            application/x-amf:
              schema:
                type: string
                format: binary
            model/vrml:
              schema:
                type: string
                format: binary
            application/json:
              schema:
                type: string
                format: binary
            application/zip:
              schema:
                type: string
                format: binary
        '404':
          description: No such resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '502':
          description: The worker process crashed on this input.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '503':
          description: All workers are busy and the queue is full; retry later.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '504':
          description: The work did not finish within its time limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/models/{model_id}/mesh:
    get:
      tags:
      - exports
      summary: A model as a triangle mesh (JSON, STL or GLB)
      description: Triangulate within ``tolerance``; ``format=stl|glb`` is the same as the export of that format.
      operationId: meshModel
      parameters:
      - name: model_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{64}$
          description: sha256 hex digest of the model.
          title: Model Id
        description: sha256 hex digest of the model.
      - name: tolerance
        in: query
        required: false
        schema:
          type: number
          exclusiveMinimum: 0
          description: Largest distance of the mesh from the surface.
          default: 0.01
          title: Tolerance
        description: Largest distance of the mesh from the surface.
      - name: angular_tolerance
        in: query
        required: false
        schema:
          type: number
          exclusiveMinimum: 0
          default: 0.5
          title: Angular Tolerance
      - name: format
        in: query
        required: false
        schema:
          enum:
          - json
          - stl
          - glb
          type: string
          description: JSON (vertices, triangles, normals, uv), STL or GLB.
          default: json
          title: Format
        description: JSON (vertices, triangles, normals, uv), STL or GLB.
      responses:
        '200':
          description: Mesh JSON (vertices, triangles, normals, uv), or the STL / GLB file.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MeshResponse'
            model/stl:
              schema:
                type: string
                format: binary
            model/gltf-binary:
              schema:
                type: string
                format: binary
        '404':
          description: No such resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '502':
          description: The worker process crashed on this input.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '503':
          description: All workers are busy and the queue is full; retry later.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '504':
          description: The work did not finish within its time limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/conversions:
    post:
      tags:
      - conversions
      summary: Upload a CAD file and convert it (asynchronous)
      description: 'Stream the file in, store it under its sha256, start a job; poll ``Location`` for progress.


        The upload also becomes a model (the job''s ``result.model_id``), to export again in other formats.'
      operationId: createConversion
      requestBody:
        content:
          multipart/form-data:
            schema:
              properties:
                file:
                  type: string
                  format: binary
                  description: The CAD file.
                target:
                  type: string
                  enum:
                  - step
                  - iges
                  - brep
                  - stl
                  - obj
                  - ply
                  - glb
                  - 3mf
                  - amf
                  - wrl
                  - json
                  title: Target
                  description: Format to convert to.
                source:
                  type: string
                  enum:
                  - step
                  - iges
                  - brep
                  - stl
                  - obj
                  - ply
                  - glb
                  - 3mf
                  - json
                  title: Source
                  description: 'Format of the upload (default: from the file name).'
                name:
                  type: string
                  maxLength: 200
                  minLength: 1
                  title: Name
                  description: 'Model name (default: the file''s).'
                schema:
                  type: string
                  enum:
                  - AP203
                  - AP214
                  - AP242
                  title: Schema
                  description: STEP application protocol.
                  default: AP214
                unit:
                  type: string
                  enum:
                  - mm
                  - cm
                  - m
                  - inch
                  title: Unit
                  description: Length unit written to STEP / IGES.
                  default: mm
                iges_mode:
                  type: string
                  enum:
                  - faces
                  - brep
                  title: Iges Mode
                  description: 'IGES: trimmed faces (144) or B-rep solids (186).'
                  default: faces
                tolerance:
                  type: number
                  exclusiveMinimum: 0.0
                  title: Tolerance
                  description: 'Mesh formats: largest distance from the surface.'
                  default: 0.01
                relative:
                  type: boolean
                  title: Relative
                  description: 'Mesh formats: tolerance as a fraction of the model''s bounding-box diagonal.'
                  default: false
                angular_tolerance:
                  type: number
                  exclusiveMinimum: 0.0
                  title: Angular Tolerance
                  description: 'Mesh formats: radians between neighbouring normals.'
                  default: 0.5
                ascii:
                  type: boolean
                  title: Ascii
                  description: 'STL / PLY: text instead of binary.'
                  default: false
                mesher:
                  type: string
                  enum:
                  - knotwork
                  - occ
                  title: Mesher
                  description: 'Mesh formats: Knotwork''s tessellator (imported B-reps too: trimmed faces, watertight, a face
                    it cannot mesh filled from BRepMesh and listed in the report''s fallback_faces) or OpenCascade''s BRepMesh.'
                  default: knotwork
                compression:
                  type: string
                  enum:
                  - none
                  - draco
                  title: Compression
                  description: 'GLB only (422 for another format): draco writes Draco-compressed primitives (KHR_draco_mesh_compression,
                    required by the file), positions quantized so each vertex moves by at most a tenth of the tolerance (the
                    bound is added to the report''s deviation; report.compression says how). Never by default: a viewer needs
                    a Draco decoder.'
                  default: none
                node:
                  type: string
                  pattern: ^[A-Za-z0-9_.:-]{1,64}$
                  title: Node
                  description: Export only this node's subtree (a sub-assembly or one part instance), placed where it sits
                    in the whole document; 404 for a node the model does not have.
                timestamp:
                  type: string
                  maxLength: 40
                  title: Timestamp
                  description: 'STEP, IGES, 3MF: the time stamp written in the file (ISO 8601 local date-time such as 2024-01-01T00:00:00)
                    for byte-reproducible output; the export''s own time by default.'
              additionalProperties: false
              type: object
              required:
              - file
              - target
              description: The file and the conversion's options.
        required: true
      responses:
        '202':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobEnvelope'
        '404':
          description: No such resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '415':
          description: Wrong content type.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '429':
          description: Too many jobs queued or running; retry later.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '503':
          description: All workers are busy and the queue is full; retry later.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/jobs/{job_id}:
    get:
      tags:
      - conversions
      summary: A job's status
      description: Status, progress (phase and fraction 0..1) and stage while it runs; the result or the error once it ended.
      operationId: getJob
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$
          description: The job's UUID.
          title: Job Id
        description: The job's UUID.
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobResponse'
        '404':
          description: No such resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/jobs/{job_id}/result:
    get:
      tags:
      - conversions
      summary: Download a finished conversion
      description: 409 while the job has not succeeded (``not_ready`` or ``job_failed``).
      operationId: getJobResult
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$
          description: The job's UUID.
          title: Job Id
        description: The job's UUID.
      responses:
        '200':
          description: The converted file; an OBJ with colours comes as a ZIP of model.obj and model.mtl.
          content:
            model/step:
              schema:
                type: string
                format: binary
            model/iges:
              schema:
                type: string
                format: binary
            application/vnd.opencascade.brep:
              schema:
                type: string
                format: binary
            model/stl:
              schema:
                type: string
                format: binary
            model/obj:
              schema:
                type: string
                format: binary
            application/x-ply:
              schema:
                type: string
                format: binary
            model/gltf-binary:
              schema:
                type: string
                format: binary
            model/3mf:
              schema:
                type: string
                format: binary
            application/x-amf:
              schema:
                type: string
                format: binary
            model/vrml:
              schema:
                type: string
                format: binary
            application/json:
              schema:
                type: string
                format: binary
            application/zip:
              schema:
                type: string
                format: binary
        '404':
          description: No such resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '409':
          description: The resource is not in a state that allows this.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '410':
          description: The resource existed but is no longer stored.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/jobs:
    get:
      tags:
      - conversions
      summary: Recent jobs
      operationId: listJobs
      parameters:
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 100
          minimum: 1
          description: How many, newest first.
          default: 20
          title: Limit
        description: How many, newest first.
      - name: status
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - queued
            - running
            - succeeded
            - failed
            type: string
          - type: 'null'
          title: Status
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobList'
        '404':
          description: No such resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/plots/curve:
    post:
      tags:
      - plots
      summary: Picture of a curve with its control polygon
      description: 'The curve, its control polygon, its control points and its points at the knots, as SVG or PNG.


        A curve of two or more dimensions is drawn in the plane of `axes` with equal scales; a 1D curve as

        the graph (t, x(t)) with its control values at the Greville abscissae. SVG shapes carry the classes

        `curve`, `control-polygon`, `control-point` and `knot`.'
      operationId: plotCurve
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CurvePlotRequest'
        required: true
      responses:
        '200':
          description: 'The picture: SVG by default, PNG when `format` is `png`.'
          content:
            image/svg+xml:
              schema:
                type: string
              example: <svg xmlns="http://www.w3.org/2000/svg" ...
            image/png:
              schema:
                type: string
                format: binary
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/plots/basis:
    post:
      tags:
      - plots
      summary: Picture of the basis functions N_i,p (and R_i,p)
      description: 'The B-spline basis functions of a knot vector over its domain, as SVG or PNG.


        Each function is drawn over its support as an SVG `path` of class `basis` with `data-family`

        (`N` or `R`) and `data-index`. With weights that differ, `kind=auto` adds a second panel with the

        rational basis R_i,p = w_i N_i,p / sum_j w_j N_j,p (The NURBS Book eq. 4.2).'
      operationId: plotBasis
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/BasisPlotRequest'
        required: true
      responses:
        '200':
          description: 'The picture: SVG by default, PNG when `format` is `png`.'
          content:
            image/svg+xml:
              schema:
                type: string
              example: <svg xmlns="http://www.w3.org/2000/svg" ...
            image/png:
              schema:
                type: string
                format: binary
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/plots/basis/values:
    post:
      tags:
      - plots
      summary: The basis functions N_i,p (and R_i,p) sampled as numbers
      description: 'Every basis function at `samples` evenly spaced parameters plus the knots inside the domain.


        `basis[i][j]` is N_i,p(t[j]) (The NURBS Book A2.2); `rational[i][j]` is R_i,p(t[j]) when the weights

        differ (null otherwise). What the playground draws in its basis panel.'
      operationId: basisValues
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/BasisValuesRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BasisValuesResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
  /v1/plots/knots:
    post:
      tags:
      - plots
      summary: A uniform or open uniform knot vector
      description: The full knot vector with repeats for `n_control` control points of `degree`.
      operationId: standardKnots
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/KnotsRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/KnotsResponse'
        '413':
          description: The body is larger than the limit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
        '422':
          description: Invalid input; `field` names it.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorResponse'
      security:
      - ApiKey: []
      - {}
components:
  schemas:
    ApproximateRequest:
      properties:
        points:
          items:
            items:
              type: number
            type: array
            minItems: 1
            description: Coordinates of one point.
          type: array
          minItems: 2
          title: Points
        degree:
          type: integer
          maximum: 25.0
          minimum: 1.0
          title: Degree
          default: 3
        n_control:
          type: integer
          minimum: 2.0
          title: N Control
          description: 'Control points of the fit: degree + 1 up to the number of points.'
        parametrization:
          type: string
          enum:
          - uniform
          - chord
          - centripetal
          title: Parametrization
          default: chord
        weights:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Weights
          description: Positive weight of each point in the least-squares sum.
      additionalProperties: false
      type: object
      required:
      - points
      - n_control
      title: ApproximateRequest
      examples:
      - degree: 2
        n_control: 4
        points:
        - - 0
          - 0
          - 0
        - - 1
          - 1
          - 0
        - - 2
          - 0
          - 0
        - - 3
          - 1
          - 0
        - - 4
          - 0
          - 0
        - - 5
          - 1
          - 0
    ApproximateResponse:
      properties:
        curve:
          $ref: '#/components/schemas/CurveOut'
        parameters:
          items:
            type: number
          type: array
          title: Parameters
        max_error:
          type: number
          title: Max Error
          description: Largest distance of a point from the curve at its parameter.
        mean_error:
          type: number
          title: Mean Error
        max_deviation:
          type: number
          title: Max Deviation
          description: 'A bound between the samples too: for t between two points'' parameters the curve lies within this
            of the segment joining the points (from the Bezier control points of each piece; not sampled).'
        condition:
          anyOf:
          - type: number
          - type: 'null'
          title: Condition
          description: Estimated condition number of the least-squares normal matrix (LAPACK's 1-norm estimate); fits above
            1e10 are refused with 422 code ill_conditioned on n_control.
      additionalProperties: false
      type: object
      required:
      - curve
      - parameters
      - max_error
      - mean_error
      - max_deviation
      - condition
      title: ApproximateResponse
      examples:
      - condition: 12.5
        curve:
          control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
        max_deviation: 0.05
        max_error: 0.01
        mean_error: 0.004
        parameters:
        - 0.0
        - 0.5
        - 1.0
    ArcConstruction:
      properties:
        type:
          type: string
          const: arc
          title: Type
        center:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Center
        radius:
          type: number
          exclusiveMinimum: 0.0
          title: Radius
        normal:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Normal
        start_angle:
          type: number
          title: Start Angle
          default: 0.0
        end_angle:
          type: number
          title: End Angle
          default: 1.5707963267948966
        reference:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Reference
      additionalProperties: false
      type: object
      required:
      - type
      - radius
      title: ArcConstruction
      examples:
      - center:
        - 0
        - 0
        - 0
        end_angle: 1.5
        radius: 2
        start_angle: 0
        type: arc
    ArcRequest:
      properties:
        center:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 2
          title: Center
          description: 2 or 3 coordinates.
        radius:
          type: number
          exclusiveMinimum: 0.0
          title: Radius
        normal:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Normal
        start_angle:
          type: number
          title: Start Angle
          description: Radians from the reference direction.
          default: 0.0
        end_angle:
          type: number
          title: End Angle
          description: Radians; 0 < end_angle - start_angle <= 2 pi.
          default: 1.5707963267948966
        reference:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 2
            description: 2 or 3 coordinates.
          - type: 'null'
          title: Reference
      additionalProperties: false
      type: object
      required:
      - center
      - radius
      title: ArcRequest
      examples:
      - center:
        - 0
        - 0
        - 0
        end_angle: 1.5707963267948966
        radius: 2
        start_angle: 0
    BasisPlotRequest:
      properties:
        curve:
          anyOf:
          - $ref: '#/components/schemas/CurveSchema'
          - type: 'null'
          description: Plot the basis of this curve's knots (and weights) ...
        degree:
          anyOf:
          - type: integer
            maximum: 25.0
            minimum: 1.0
          - type: 'null'
          title: Degree
          description: '... or give degree, knots and optional weights.'
        knots:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Knots
          description: Full knot vector with repeats (with `degree`).
        weights:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Weights
          description: One positive weight per basis function (with `degree`).
        format:
          type: string
          enum:
          - svg
          - png
          title: Format
          description: '`svg` (image/svg+xml) or `png` (image/png).'
          default: svg
        samples:
          type: integer
          maximum: 20000.0
          minimum: 2.0
          title: Samples
          description: Evenly spaced parameters drawn (the knots inside the domain are added).
          default: 512
        title:
          anyOf:
          - type: string
            maxLength: 200
          - type: 'null'
          title: Title
          description: Shown above the plot.
        style:
          $ref: '#/components/schemas/PlotStyleSchema'
        width:
          type: integer
          maximum: 4096.0
          minimum: 16.0
          title: Width
          description: Pixels.
          default: 640
        height:
          type: integer
          maximum: 4096.0
          minimum: 16.0
          title: Height
          description: Pixels.
          default: 320
        kind:
          type: string
          enum:
          - auto
          - bspline
          - rational
          - both
          title: Kind
          description: '`bspline`: N_i,p; `rational`: R_i,p; `both`: two panels; `auto`: N_i,p, plus R_i,p when the weights
            differ.'
          default: auto
        labels:
          type: boolean
          title: Labels
          description: Label each function (up to 40 functions).
          default: true
      additionalProperties: false
      type: object
      title: BasisPlotRequest
      examples:
      - degree: 2
        knots:
        - 0
        - 0
        - 0
        - 1
        - 2
        - 3
        - 4
        - 4
        - 5
        - 5
        - 5
      - curve:
          control_points:
          - - 0
            - 0
          - - 1
            - 2
          - - 3
            - 2
          - - 4
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 3
          - 1
          - 1
        format: png
        height: 480
        kind: both
        width: 640
    BasisValuesRequest:
      properties:
        curve:
          anyOf:
          - $ref: '#/components/schemas/CurveSchema'
          - type: 'null'
          description: Plot the basis of this curve's knots (and weights) ...
        degree:
          anyOf:
          - type: integer
            maximum: 25.0
            minimum: 1.0
          - type: 'null'
          title: Degree
          description: '... or give degree, knots and optional weights.'
        knots:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Knots
          description: Full knot vector with repeats (with `degree`).
        weights:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Weights
          description: One positive weight per basis function (with `degree`).
        samples:
          type: integer
          maximum: 20000.0
          minimum: 2.0
          title: Samples
          description: Evenly spaced parameters (the knots inside the domain are added).
          default: 256
      additionalProperties: false
      type: object
      title: BasisValuesRequest
      examples:
      - curve:
          control_points:
          - - 0
            - 0
          - - 1
            - 2
          - - 3
            - 2
          - - 4
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 3
          - 1
          - 1
        samples: 5
    BasisValuesResponse:
      properties:
        degree:
          type: integer
          title: Degree
        knots:
          items:
            type: number
          type: array
          title: Knots
        domain:
          items:
            type: number
          type: array
          title: Domain
          description: '[start, end] of the parameter.'
        t:
          items:
            type: number
          type: array
          title: T
          description: (k,) parameters, increasing.
        basis:
          items:
            items:
              type: number
            type: array
          type: array
          title: Basis
          description: '(n + 1, k): basis[i][j] = N_i,p(t[j]).'
        rational:
          anyOf:
          - items:
              items:
                type: number
              type: array
            type: array
          - type: 'null'
          title: Rational
          description: '(n + 1, k): R_i,p(t[j]) when the weights differ, else null.'
        weights:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Weights
      additionalProperties: false
      type: object
      required:
      - degree
      - knots
      - domain
      - t
      - basis
      - rational
      - weights
      title: BasisValuesResponse
      examples:
      - basis:
        - - 1
          - 0.5
          - 0
        - - 0
          - 0.5
          - 1
        degree: 1
        domain:
        - 0
        - 1
        knots:
        - 0
        - 0
        - 1
        - 1
        t:
        - 0
        - 0.5
        - 1
    BezierPiece:
      properties:
        control_points:
          items:
            items:
              type: number
            type: array
            minItems: 1
            description: Coordinates of one point.
          type: array
          minItems: 2
          title: Control Points
        weights:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Weights
      additionalProperties: false
      type: object
      required:
      - control_points
      title: BezierPiece
      examples:
      - control_points:
        - - 2
          - 0
        - - 3
          - -1
        - - 4
          - 0
        weights:
        - 1
        - 0.5
        - 1
    CircleConstruction:
      properties:
        type:
          type: string
          const: circle
          title: Type
        center:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Center
        radius:
          type: number
          exclusiveMinimum: 0.0
          title: Radius
        normal:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Normal
        reference:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Reference
      additionalProperties: false
      type: object
      required:
      - type
      - radius
      title: CircleConstruction
      description: A circle built by Knotwork and by OpenCascade (``Edge.make_circle``).
      examples:
      - center:
        - 0
        - 0
        - 0
        radius: 2
        type: circle
    CircleRequest:
      properties:
        center:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 2
          title: Center
          description: 2 or 3 coordinates.
        radius:
          type: number
          exclusiveMinimum: 0.0
          title: Radius
        normal:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Normal
          description: Plane normal (3D only; default +Z).
        reference:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 2
            description: 2 or 3 coordinates.
          - type: 'null'
          title: Reference
          description: Direction of the start point from the center.
      additionalProperties: false
      type: object
      required:
      - center
      - radius
      title: CircleRequest
      examples:
      - center:
        - 0
        - 0
        - 0
        normal:
        - 0
        - 0
        - 1
        radius: 5
    CreateModelRequest:
      properties:
        geometry:
          anyOf:
          - oneOf:
            - $ref: '#/components/schemas/CurveSchema'
            - $ref: '#/components/schemas/SurfaceSchema'
            - $ref: '#/components/schemas/ModelGeometrySchema'
            - $ref: '#/components/schemas/DocumentSchema'
            discriminator:
              propertyName: type
              mapping:
                bspline_curve: '#/components/schemas/CurveSchema'
                bspline_surface: '#/components/schemas/SurfaceSchema'
                document: '#/components/schemas/DocumentSchema'
                model: '#/components/schemas/ModelGeometrySchema'
          - type: 'null'
          title: Geometry
        faces:
          anyOf:
          - items:
              $ref: '#/components/schemas/SurfaceSchema'
            type: array
          - type: 'null'
          title: Faces
          description: NURBS faces (sewn into a shell or solid on export).
        curves:
          anyOf:
          - items:
              $ref: '#/components/schemas/CurveSchema'
            type: array
          - type: 'null'
          title: Curves
          description: Wire curves.
        name:
          anyOf:
          - type: string
            maxLength: 200
            minLength: 1
          - type: 'null'
          title: Name
        color:
          anyOf:
          - anyOf:
            - items:
                type: number
                maximum: 1.0
                minimum: 0.0
              type: array
            - type: string
              pattern: ^#[0-9a-fA-F]{6}$
            description: '[r, g, b] with components in [0, 1], or "#rrggbb".'
          - type: 'null'
          title: Color
      additionalProperties: false
      type: object
      title: CreateModelRequest
      description: Either ``geometry`` (a curve, a surface, a flat model or a document) or ``faces`` and/or ``curves``.
      examples:
      - color: '#c0c0c0'
        geometry:
          control_points:
          - - 1
            - 0
            - 0
          - - 1
            - 1
            - 0
          - - 0
            - 1
            - 0
          - - -1
            - 1
            - 0
          - - -1
            - 0
            - 0
          - - -1
            - -1
            - 0
          - - 0
            - -1
            - 0
          - - 1
            - -1
            - 0
          - - 1
            - 0
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.25
          - 0.25
          - 0.5
          - 0.5
          - 0.75
          - 0.75
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
        name: ring
    CurveLengthRequest:
      properties:
        curve:
          $ref: '#/components/schemas/CurveSchema'
        start:
          anyOf:
          - type: number
          - type: 'null'
          title: Start
          description: 'Where the range starts (default: the domain''s start).'
        end:
          anyOf:
          - type: number
          - type: 'null'
          title: End
          description: 'Where it ends (default: the domain''s end).'
        lengths:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Lengths
          description: 'Arc lengths measured from start, each in [0, length from start to the domain''s end]: the parameters
            where they are reached are returned (arc-length reparametrization).'
        tolerance:
          type: number
          exclusiveMinimum: 0.0
          title: Tolerance
          description: Relative accuracy of the lengths (adaptive Gauss-Kronrod), in [1e-14, 1e-3].
          default: 1.0e-10
      additionalProperties: false
      type: object
      required:
      - curve
      title: CurveLengthRequest
      examples:
      - curve:
          control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
      - curve:
          control_points:
          - - 1
            - 0
            - 0
          - - 1
            - 1
            - 0
          - - 0
            - 1
            - 0
          - - -1
            - 1
            - 0
          - - -1
            - 0
            - 0
          - - -1
            - -1
            - 0
          - - 0
            - -1
            - 0
          - - 1
            - -1
            - 0
          - - 1
            - 0
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.25
          - 0.25
          - 0.5
          - 0.5
          - 0.75
          - 0.75
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
        lengths:
        - 0
        - 1
        - 2
        start: 0.25
    CurveLengthResponse:
      properties:
        length:
          type: number
          title: Length
          description: Arc length from start to end.
        start:
          type: number
          title: Start
        end:
          type: number
          title: End
        parameters:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Parameters
          description: Where each of lengths is reached; null without lengths.
      additionalProperties: false
      type: object
      required:
      - length
      - start
      - end
      - parameters
      title: CurveLengthResponse
      examples:
      - end: 1.0
        length: 6.283185307179586
        parameters:
        - 0.25
        - 0.4092
        - 0.5685
        start: 0.0
    CurveOut:
      properties:
        type:
          type: string
          const: bspline_curve
          title: Type
        degree:
          type: integer
          title: Degree
        knots:
          items:
            type: number
          type: array
          title: Knots
        control_points:
          items:
            items:
              type: number
            type: array
          type: array
          title: Control Points
        weights:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Weights
      additionalProperties: false
      type: object
      required:
      - type
      - degree
      - knots
      - control_points
      - weights
      title: CurveOut
      description: A curve in the kernel's wire format.
      examples:
      - control_points:
        - - 0
          - 0
          - 0
        - - 1
          - 2
          - 0
        - - 3
          - 2
          - 0
        - - 4
          - 0
          - 1
        - - 5
          - -1
          - 2
        degree: 3
        knots:
        - 0
        - 0
        - 0
        - 0
        - 0.5
        - 1
        - 1
        - 1
        - 1
        type: bspline_curve
    CurvePlotRequest:
      properties:
        format:
          type: string
          enum:
          - svg
          - png
          title: Format
          description: '`svg` (image/svg+xml) or `png` (image/png).'
          default: svg
        samples:
          type: integer
          maximum: 20000.0
          minimum: 2.0
          title: Samples
          description: Evenly spaced parameters drawn (the knots inside the domain are added).
          default: 512
        title:
          anyOf:
          - type: string
            maxLength: 200
          - type: 'null'
          title: Title
          description: Shown above the plot.
        style:
          $ref: '#/components/schemas/PlotStyleSchema'
        curve:
          $ref: '#/components/schemas/CurveSchema'
        width:
          type: integer
          maximum: 4096.0
          minimum: 16.0
          title: Width
          description: Pixels.
          default: 640
        height:
          type: integer
          maximum: 4096.0
          minimum: 16.0
          title: Height
          description: Pixels.
          default: 480
        axes:
          items:
            type: integer
          type: array
          maxItems: 2
          minItems: 2
          title: Axes
          description: The two coordinates drawn (a 1D curve is drawn as (t, x)).
          default:
          - 0
          - 1
        control_polygon:
          type: boolean
          title: Control Polygon
          description: Draw the control polygon.
          default: true
        control_points:
          type: boolean
          title: Control Points
          description: Mark the control points.
          default: true
        knots:
          type: boolean
          title: Knots
          description: Mark the points of the curve at its knots.
          default: true
      additionalProperties: false
      type: object
      required:
      - curve
      title: CurvePlotRequest
      examples:
      - curve:
          control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
        height: 480
        width: 640
      - curve:
          control_points:
          - - 0
            - 0
          - - 1
            - 2
          - - 3
            - 2
          - - 4
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 3
          - 1
          - 1
        format: png
        height: 300
        style:
          curve_color: '#000000'
          curve_width: 3
        width: 400
    CurveResponse:
      properties:
        curve:
          $ref: '#/components/schemas/CurveOut'
      additionalProperties: false
      type: object
      required:
      - curve
      title: CurveResponse
      examples:
      - curve:
          control_points:
          - - 1
            - 0
            - 0
          - - 1
            - 1
            - 0
          - - 0
            - 1
            - 0
          - - -1
            - 1
            - 0
          - - -1
            - 0
            - 0
          - - -1
            - -1
            - 0
          - - 0
            - -1
            - 0
          - - 1
            - -1
            - 0
          - - 1
            - 0
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.25
          - 0.25
          - 0.5
          - 0.5
          - 0.75
          - 0.75
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
    CurveSchema:
      oneOf:
      - required:
        - control_points
      - required:
        - homogeneous_points
      properties:
        type:
          type: string
          const: bspline_curve
          title: Type
          default: bspline_curve
        degree:
          type: integer
          maximum: 25.0
          minimum: 1.0
          title: Degree
          description: Polynomial degree, 1..25 (OpenCascade's limit).
        knots:
          items:
            type: number
          type: array
          minItems: 4
          title: Knots
          description: Non-decreasing, n + degree + 2 values.
        control_points:
          items:
            items:
              type: number
            type: array
            minItems: 1
            description: Coordinates of one point.
          type: array
          minItems: 2
          title: Control Points
          description: '(n + 1, dim) points. The control points come in one of two forms: control_points (with optional weights),
            or homogeneous_points, each (w x, w y[, w z], w): exactly one of the two.'
        weights:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Weights
          description: n + 1 positive weights for NURBS (with control_points); null otherwise.
        homogeneous_points:
          anyOf:
          - items:
              items:
                type: number
              type: array
              minItems: 2
              description: '(w x, w y[, w z], w): a control point times its weight, then the weight.'
            type: array
            minItems: 2
          - type: 'null'
          title: Homogeneous Points
          description: '(n + 1, dim + 1): the control points times their weights, the weights last (geomdl''s ctrlptsw, splipy''s
            and verb''s rational form), instead of control_points and weights.'
      additionalProperties: false
      type: object
      required:
      - degree
      - knots
      title: CurveSchema
      description: 'A B-spline or NURBS curve: ``degree``, the full knot vector with repeats, control points, optional weights.


        The curve lives on ``[knots[degree], knots[n + 1]]`` for ``n + 1`` control points.'
      examples:
      - control_points:
        - - 0
          - 0
          - 0
        - - 1
          - 2
          - 0
        - - 3
          - 2
          - 0
        - - 4
          - 0
          - 1
        - - 5
          - -1
          - 2
        degree: 3
        knots:
        - 0
        - 0
        - 0
        - 0
        - 0.5
        - 1
        - 1
        - 1
        - 1
        type: bspline_curve
      - control_points:
        - - 1
          - 0
          - 0
        - - 1
          - 1
          - 0
        - - 0
          - 1
          - 0
        - - -1
          - 1
          - 0
        - - -1
          - 0
          - 0
        - - -1
          - -1
          - 0
        - - 0
          - -1
          - 0
        - - 1
          - -1
          - 0
        - - 1
          - 0
          - 0
        degree: 2
        knots:
        - 0
        - 0
        - 0
        - 0.25
        - 0.25
        - 0.5
        - 0.5
        - 0.75
        - 0.75
        - 1
        - 1
        - 1
        type: bspline_curve
        weights:
        - 1
        - 0.7071067811865476
        - 1
        - 0.7071067811865476
        - 1
        - 0.7071067811865476
        - 1
        - 0.7071067811865476
        - 1
      - degree: 2
        homogeneous_points:
        - - 1
          - 0
          - 1
        - - 0.7071067811865476
          - 0.7071067811865476
          - 0.7071067811865476
        - - 0
          - 1
          - 1
        knots:
        - 0
        - 0
        - 0
        - 1
        - 1
        - 1
        type: bspline_curve
    DocumentSchema:
      properties:
        type:
          type: string
          const: document
          title: Type
        version:
          type: integer
          const: 1
          title: Version
          default: 1
        name:
          type: string
          maxLength: 200
          title: Name
          default: model
        unit:
          anyOf:
          - type: string
            enum:
            - mm
            - cm
            - m
            - um
            - km
            - inch
            - ft
          - type: 'null'
          title: Unit
          default: mm
        root:
          type: string
          pattern: ^[A-Za-z0-9_.:-]{1,64}$
          title: Root
          default: n0
        nodes:
          items:
            $ref: '#/components/schemas/NodeSchema'
          type: array
          minItems: 1
          title: Nodes
        parts:
          items:
            $ref: '#/components/schemas/PartSchema'
          type: array
          minItems: 1
          title: Parts
      additionalProperties: false
      type: object
      required:
      - type
      - nodes
      - parts
      title: DocumentSchema
      description: 'A CAD document, version 1: a tree of nodes (assemblies and instances) over parts (see the README).


        Every node but the root has exactly one parent; a part used N times is stored once and referenced by

        N instance nodes. Lengths are millimetres; ``unit`` records the source file''s unit.'
      examples:
      - name: pair
        nodes:
        - children:
          - n1
          - n2
          id: n0
          name: pair
        - id: n1
          name: ring_1
          part: p0
        - color: '#ff0000'
          id: n2
          name: ring_2
          part: p0
          transform:
          - 1
          - 0
          - 0
          - 5
          - 0
          - 1
          - 0
          - 0
          - 0
          - 0
          - 1
          - 0
          - 0
          - 0
          - 0
          - 1
        parts:
        - curves:
          - control_points:
            - - 1
              - 0
              - 0
            - - 1
              - 1
              - 0
            - - 0
              - 1
              - 0
            - - -1
              - 1
              - 0
            - - -1
              - 0
              - 0
            - - -1
              - -1
              - 0
            - - 0
              - -1
              - 0
            - - 1
              - -1
              - 0
            - - 1
              - 0
              - 0
            degree: 2
            knots:
            - 0
            - 0
            - 0
            - 0.25
            - 0.25
            - 0.5
            - 0.5
            - 0.75
            - 0.75
            - 1
            - 1
            - 1
            type: bspline_curve
            weights:
            - 1
            - 0.7071067811865476
            - 1
            - 0.7071067811865476
            - 1
            - 0.7071067811865476
            - 1
            - 0.7071067811865476
            - 1
          id: p0
          name: ring
        root: n0
        type: document
        unit: mm
        version: 1
    ErrorDetail:
      properties:
        code:
          type: string
          title: Code
          description: 'Machine-readable reason: `validation_error`, `invalid_geometry`, `limit_exceeded`, `not_found`, `payload_too_large`,
            `queue_full`, ...'
        message:
          type: string
          title: Message
          description: What is wrong, for people.
        field:
          anyOf:
          - type: string
          - type: 'null'
          title: Field
          description: The request field at fault (`curve.knots[7]`, `tolerance`), or null.
      additionalProperties: false
      type: object
      required:
      - code
      - message
      - field
      title: ErrorDetail
      examples:
      - code: limit_exceeded
        field: params
        message: 'params: 2000000 values exceed the limit of 1000000'
    ErrorResponse:
      properties:
        error:
          $ref: '#/components/schemas/ErrorDetail'
      additionalProperties: false
      type: object
      required:
      - error
      title: ErrorResponse
      description: The error envelope of every non-2xx response.
      examples:
      - error:
          code: invalid_geometry
          field: curve.knots[7]
          message: 'knots must be non-decreasing: knots[7]=0.5 < knots[6]=1.0'
    EvaluateCurveRequest:
      properties:
        curve:
          $ref: '#/components/schemas/CurveSchema'
        params:
          anyOf:
          - items:
              type: number
            type: array
          - $ref: '#/components/schemas/ParamCount'
          title: Params
          description: 'Parameters inside the domain, or {"count": N} for N evenly spaced ones.'
        derivatives:
          type: integer
          maximum: 25.0
          minimum: 0.0
          title: Derivatives
          description: Also return derivatives up to this order (exact for NURBS).
          default: 0
      additionalProperties: false
      type: object
      required:
      - curve
      - params
      title: EvaluateCurveRequest
      examples:
      - curve:
          control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
        derivatives: 1
        params:
        - 0
        - 0.25
        - 0.5
        - 1
      - curve:
          control_points:
          - - 1
            - 0
            - 0
          - - 1
            - 1
            - 0
          - - 0
            - 1
            - 0
          - - -1
            - 1
            - 0
          - - -1
            - 0
            - 0
          - - -1
            - -1
            - 0
          - - 0
            - -1
            - 0
          - - 1
            - -1
            - 0
          - - 1
            - 0
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.25
          - 0.25
          - 0.5
          - 0.5
          - 0.75
          - 0.75
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
        params:
          count: 5
    EvaluateCurveResponse:
      properties:
        params:
          items:
            type: number
          type: array
          title: Params
          description: The parameters evaluated.
        points:
          items:
            items:
              type: number
            type: array
          type: array
          title: Points
          description: '(n, dim): C(t) at each parameter.'
        derivatives:
          items:
            items:
              items:
                type: number
              type: array
            type: array
          type: array
          title: Derivatives
          description: '(k, n, dim): entry k - 1 holds the k-th derivative at each parameter; empty for k = 0.'
      additionalProperties: false
      type: object
      required:
      - params
      - points
      - derivatives
      title: EvaluateCurveResponse
      examples:
      - derivatives: []
        params:
        - 0.0
        - 1.0
        points:
        - - 0
          - 0
          - 0
        - - 5
          - -1
          - 2
    EvaluateSurfaceRequest:
      properties:
        surface:
          $ref: '#/components/schemas/SurfaceSchema'
        params:
          anyOf:
          - items:
              items:
                type: number
              type: array
            type: array
          - $ref: '#/components/schemas/ParamGrid'
          title: Params
          description: '[[u, v], ...] inside the domain, or {"grid": [nu, nv]}.'
        derivatives:
          type: integer
          maximum: 4.0
          minimum: 0.0
          title: Derivatives
          description: Also return partial derivatives up to this total order.
          default: 0
      additionalProperties: false
      type: object
      required:
      - surface
      - params
      title: EvaluateSurfaceRequest
      examples:
      - derivatives: 1
        params:
        - - 0
          - 0
        - - 0.5
          - 0.5
        - - 1
          - 1
        surface:
          control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
      - params:
          grid:
          - 3
          - 2
        surface:
          control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
    EvaluateSurfaceResponse:
      properties:
        params:
          items:
            items:
              type: number
            type: array
          type: array
          title: Params
          description: '(n, 2): the (u, v) evaluated; a grid is listed u-major.'
        points:
          items:
            items:
              type: number
            type: array
          type: array
          title: Points
          description: '(n, dim): S(u, v).'
        derivatives:
          additionalProperties:
            items:
              items:
                type: number
              type: array
            type: array
          type: object
          title: Derivatives
          description: Partial derivatives by name "u{i}v{j}" (i times in u, j in v), each (n, dim).
        grid:
          anyOf:
          - items:
              type: integer
            type: array
          - type: 'null'
          title: Grid
          description: '[nu, nv] when params was a grid.'
      additionalProperties: false
      type: object
      required:
      - params
      - points
      - derivatives
      title: EvaluateSurfaceResponse
      examples:
      - derivatives: {}
        params:
        - - 0.0
          - 0.0
        - - 1.0
          - 1.0
        points:
        - - 0
          - 0
          - 0
        - - 1
          - 1
          - 1
    ExtrudeConstruction:
      properties:
        type:
          type: string
          const: extrude
          title: Type
        curve:
          $ref: '#/components/schemas/CurveSchema'
        vector:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Vector
          description: x, y, z.
      additionalProperties: false
      type: object
      required:
      - type
      - curve
      - vector
      title: ExtrudeConstruction
      examples:
      - curve:
          control_points:
          - - 6.5
            - 0
            - 0
          - - 6.5
            - 0
            - 1.5
          - - 5
            - 0
            - 1.5
          - - 3.5
            - 0
            - 1.5
          - - 3.5
            - 0
            - 0
          - - 3.5
            - 0
            - -1.5
          - - 5
            - 0
            - -1.5
          - - 6.5
            - 0
            - -1.5
          - - 6.5
            - 0
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.25
          - 0.25
          - 0.5
          - 0.5
          - 0.75
          - 0.75
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
        type: extrude
        vector:
        - 0
        - 3
        - 0
    HealthResponse:
      properties:
        status:
          type: string
          enum:
          - ok
          - degraded
          title: Status
          description: '"degraded" while no worker process is up.'
        version:
          type: string
          title: Version
        opencascade:
          anyOf:
          - type: string
          - type: 'null'
          title: Opencascade
          description: OpenCascade (OCCT) version the workers run.
        ocp:
          anyOf:
          - type: string
          - type: 'null'
          title: Ocp
          description: Version of the OCP Python bindings.
        jobs:
          type: string
          title: Jobs
          description: 'Job backend: "embedded" or "celery".'
        workers:
          $ref: '#/components/schemas/HealthWorkers'
      additionalProperties: false
      type: object
      required:
      - status
      - version
      - opencascade
      - ocp
      - jobs
      - workers
      title: HealthResponse
      examples:
      - jobs: embedded
        ocp: 7.9.3.1.1
        opencascade: 7.9.3
        status: ok
        version: 0.1.0
        workers:
          alive: 2
          busy: 0
          queued: 0
          size: 2
    HealthWorkers:
      properties:
        size:
          type: integer
          title: Size
        alive:
          type: integer
          title: Alive
        busy:
          type: integer
          title: Busy
        queued:
          type: integer
          title: Queued
      additionalProperties: false
      type: object
      required:
      - size
      - alive
      - busy
      - queued
      title: HealthWorkers
      examples:
      - alive: 2
        busy: 1
        queued: 0
        size: 2
    InsertKnotRequest:
      properties:
        curve:
          $ref: '#/components/schemas/CurveSchema'
        t:
          type: number
          title: T
          description: Strictly inside the domain.
        times:
          type: integer
          maximum: 25.0
          minimum: 1.0
          title: Times
          description: How many times; the multiplicity may not exceed the degree.
          default: 1
      additionalProperties: false
      type: object
      required:
      - curve
      - t
      title: InsertKnotRequest
      examples:
      - curve:
          control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
        t: 0.25
        times: 1
    InterpolateRequest:
      properties:
        points:
          items:
            items:
              type: number
            type: array
            minItems: 1
            description: Coordinates of one point.
          type: array
          minItems: 2
          title: Points
          description: (m + 1, dim) points to pass through.
        degree:
          type: integer
          maximum: 25.0
          minimum: 1.0
          title: Degree
          default: 3
        parametrization:
          type: string
          enum:
          - uniform
          - chord
          - centripetal
          title: Parametrization
          default: chord
        closed:
          type: boolean
          title: Closed
          description: A periodic curve through the points and back to the first.
          default: false
        start_derivative:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Start Derivative
          description: Tangent to match at the first point.
        end_derivative:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: End Derivative
          description: Tangent to match at the last point.
        parameters:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Parameters
          description: 'The parameter of each point, strictly increasing (scipy''s x); default: from parametrization. The
            curve''s domain runs from the first to the last.'
        knots:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Knots
          description: 'The full knot vector, n + degree + 2 values (scipy''s t): its domain must hold the parameters and
            every basis function needs a parameter where it is non-zero (Schoenberg-Whitney); default: averaging.'
        end_condition:
          anyOf:
          - type: string
            enum:
            - natural
            - not-a-knot
          - type: 'null'
          title: End Condition
          description: 'Cubics, instead of end derivatives: "natural" (zero second derivative at both ends, scipy''s bc_type="natural")
            or "not-a-knot" (one cubic across each pair of end spans).'
      additionalProperties: false
      type: object
      required:
      - points
      title: InterpolateRequest
      examples:
      - degree: 3
        parametrization: chord
        points:
        - - 0
          - 0
          - 0
        - - 1
          - 1
          - 0
        - - 2
          - 0
          - 0
        - - 3
          - 1
          - 0
        - - 4
          - 0
          - 0
        - - 5
          - 1
          - 0
      - end_condition: natural
        parameters:
        - 0
        - 1
        - 2
        - 3
        - 4
        - 5
        points:
        - - 0
          - 0
          - 0
        - - 1
          - 1
          - 0
        - - 2
          - 0
          - 0
        - - 3
          - 1
          - 0
        - - 4
          - 0
          - 0
        - - 5
          - 1
          - 0
    InterpolateResponse:
      properties:
        curve:
          $ref: '#/components/schemas/CurveOut'
        parameters:
          items:
            type: number
          type: array
          title: Parameters
          description: Where the curve passes through each point.
      additionalProperties: false
      type: object
      required:
      - curve
      - parameters
      title: InterpolateResponse
      examples:
      - curve:
          control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
        parameters:
        - 0.0
        - 0.5
        - 1.0
    IsocurveRequest:
      properties:
        surface:
          $ref: '#/components/schemas/SurfaceSchema'
        direction:
          type: string
          enum:
          - u
          - v
          title: Direction
          description: 'The direction held fixed: "u" gives v -> S(t, v) (OpenCascade''s UIso), "v" gives u -> S(u, t).'
        t:
          type: number
          title: T
          description: Where it is held, inside that direction's domain.
        start:
          anyOf:
          - type: number
          - type: 'null'
          title: Start
          description: 'Range of the curve to measure (default: its domain).'
        end:
          anyOf:
          - type: number
          - type: 'null'
          title: End
        lengths:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Lengths
          description: 'Arc lengths from start: the curve parameters where they are reached.'
        tolerance:
          type: number
          exclusiveMinimum: 0.0
          title: Tolerance
          description: Relative accuracy of the lengths, in [1e-14, 1e-3].
          default: 1.0e-10
      additionalProperties: false
      type: object
      required:
      - surface
      - direction
      - t
      title: IsocurveRequest
      examples:
      - direction: u
        lengths:
        - 0.5
        surface:
          control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
        t: 0.5
    IsocurveResponse:
      properties:
        curve:
          $ref: '#/components/schemas/CurveOut'
          description: The isocurve (exact), on the other direction's knots.
        length:
          type: number
          title: Length
          description: Its arc length from start to end.
        start:
          type: number
          title: Start
        end:
          type: number
          title: End
        parameters:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Parameters
          description: Where each of lengths is reached; null without lengths.
      additionalProperties: false
      type: object
      required:
      - curve
      - length
      - start
      - end
      - parameters
      title: IsocurveResponse
      examples:
      - curve:
          control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
        end: 1.0
        length: 1.2
        parameters:
        - 0.41
        start: 0.0
    JobEnvelope:
      properties:
        job:
          $ref: '#/components/schemas/JobResponse'
      additionalProperties: false
      type: object
      required:
      - job
      title: JobEnvelope
      examples:
      - job:
          created_at: '2026-12-13T12:00:00.000000+00:00'
          id: 0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10
          kind: convert
          links:
            result: /v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10/result
            self: /v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10
          progress:
            fraction: 0.45
            phase: mesh
          source: step
          stage: exporting stl
          started_at: '2026-12-13T12:00:00.010000+00:00'
          status: running
          target: stl
    JobLinks:
      properties:
        self:
          type: string
          title: Self
        result:
          type: string
          title: Result
      additionalProperties: false
      type: object
      required:
      - self
      - result
      title: JobLinks
      examples:
      - result: /v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10/result
        self: /v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10
    JobList:
      properties:
        jobs:
          items:
            $ref: '#/components/schemas/JobResponse'
          type: array
          title: Jobs
      additionalProperties: false
      type: object
      required:
      - jobs
      title: JobList
      examples:
      - jobs:
        - created_at: '2026-12-13T12:00:00.000000+00:00'
          id: 0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10
          kind: convert
          links:
            result: /v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10/result
            self: /v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10
          progress:
            fraction: 0.45
            phase: mesh
          source: step
          stage: exporting stl
          started_at: '2026-12-13T12:00:00.010000+00:00'
          status: running
          target: stl
    JobProgress:
      properties:
        phase:
          type: string
          title: Phase
          description: 'The phase the job is in: queued, started, then its task''s own in order (a conversion: read, mesh
            for a mesh format, write). A job that succeeded stays in its last phase with fraction 1; a job that failed stays
            in the phase it failed in.'
          examples:
          - mesh
        fraction:
          type: number
          maximum: 1.0
          minimum: 0.0
          title: Fraction
          description: The job's fraction done, over all its phases; it never goes back.
      additionalProperties: false
      type: object
      required:
      - phase
      - fraction
      title: JobProgress
      description: 'How far a job got: its phase and the job''s fraction done.'
    JobResponse:
      properties:
        id:
          type: string
          title: Id
        kind:
          type: string
          title: Kind
        status:
          type: string
          enum:
          - queued
          - running
          - succeeded
          - failed
          title: Status
        progress:
          $ref: '#/components/schemas/JobProgress'
        stage:
          type: string
          title: Stage
          description: What the job is doing now, in words.
        created_at:
          type: string
          title: Created At
        started_at:
          anyOf:
          - type: string
          - type: 'null'
          title: Started At
        finished_at:
          anyOf:
          - type: string
          - type: 'null'
          title: Finished At
        error:
          anyOf:
          - $ref: '#/components/schemas/ErrorDetail'
          - type: 'null'
        result:
          anyOf:
          - $ref: '#/components/schemas/JobResult'
          - type: 'null'
        source:
          anyOf:
          - type: string
          - type: 'null'
          title: Source
        target:
          anyOf:
          - type: string
          - type: 'null'
          title: Target
        links:
          $ref: '#/components/schemas/JobLinks'
      additionalProperties: false
      type: object
      required:
      - id
      - kind
      - status
      - progress
      - stage
      - created_at
      - started_at
      - finished_at
      - error
      - result
      - links
      title: JobResponse
      examples:
      - created_at: '2026-12-13T12:00:00.000000+00:00'
        id: 0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10
        kind: convert
        links:
          result: /v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10/result
          self: /v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10
        progress:
          fraction: 0.45
          phase: mesh
        source: step
        stage: exporting stl
        started_at: '2026-12-13T12:00:00.010000+00:00'
        status: running
        target: stl
    JobResult:
      properties:
        model_id:
          type: string
          title: Model Id
          description: 'The uploaded file as a model: export it again in other formats.'
        model_url:
          type: string
          title: Model Url
          description: 'The model: its document tree and reports (GET), the link to export it whole or one node (?node=) in
            other formats.'
        download_url:
          type: string
          title: Download Url
        format:
          type: string
          title: Format
        media_type:
          type: string
          title: Media Type
        size:
          type: integer
          title: Size
          description: Bytes of the converted file.
        report:
          additionalProperties: true
          type: object
          title: Report
      additionalProperties: false
      type: object
      required:
      - model_id
      - model_url
      - download_url
      - format
      - media_type
      - size
      - report
      title: JobResult
      examples:
      - download_url: /v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10/result
        format: stl
        media_type: model/stl
        model_id: 9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f
        model_url: /v1/models/9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f
        report:
          export:
            triangles: 12
          import:
            solids: 1
        size: 684
    JoinBezierRequest:
      properties:
        pieces:
          items:
            anyOf:
            - items:
                items:
                  type: number
                type: array
                minItems: 1
                description: Coordinates of one point.
              type: array
            - $ref: '#/components/schemas/BezierPiece'
          type: array
          minItems: 1
          title: Pieces
          description: Bezier control polygons of one degree; each starts where the previous ends.
      additionalProperties: false
      type: object
      required:
      - pieces
      title: JoinBezierRequest
      examples:
      - pieces:
        - - - 0
            - 0
          - - 1
            - 1
          - - 2
            - 0
        - - - 2
            - 0
          - - 3
            - -1
          - - 4
            - 0
    KnotsRequest:
      properties:
        degree:
          type: integer
          maximum: 25.0
          minimum: 1.0
          title: Degree
        n_control:
          type: integer
          maximum: 1000.0
          minimum: 2.0
          title: N Control
          description: Number of control points (basis functions).
        mode:
          type: string
          enum:
          - uniform
          - open_uniform
          title: Mode
          description: '`uniform`: 0, 1, ..., n + p + 1 (domain [p, n + 1]); `open_uniform`: p + 1 zeros, equally spaced interior
            knots, p + 1 ones.'
      additionalProperties: false
      type: object
      required:
      - degree
      - n_control
      - mode
      title: KnotsRequest
      examples:
      - degree: 3
        mode: open_uniform
        n_control: 6
    KnotsResponse:
      properties:
        knots:
          items:
            type: number
          type: array
          title: Knots
        domain:
          items:
            type: number
          type: array
          title: Domain
      additionalProperties: false
      type: object
      required:
      - knots
      - domain
      title: KnotsResponse
      examples:
      - domain:
        - 0
        - 1
        knots:
        - 0
        - 0
        - 0
        - 0
        - 0.5
        - 1
        - 1
        - 1
        - 1
    MeshInSchema:
      properties:
        vertices:
          items:
            items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
          type: array
          minItems: 1
          title: Vertices
        triangles:
          items:
            items:
              type: integer
            type: array
            maxItems: 3
            minItems: 3
          type: array
          minItems: 1
          title: Triangles
      additionalProperties: false
      type: object
      required:
      - vertices
      - triangles
      title: MeshInSchema
      description: 'Imported triangles: vertices and counter-clockwise vertex-index triples (millimetres).'
    MeshResponse:
      properties:
        vertices:
          items:
            items:
              type: number
            type: array
          type: array
          title: Vertices
          description: (nv, 3)
        triangles:
          items:
            items:
              type: integer
            type: array
          type: array
          title: Triangles
          description: (nt, 3) indices into vertices.
        normals:
          anyOf:
          - items:
              items:
                type: number
              type: array
            type: array
          - type: 'null'
          title: Normals
          description: (nv, 3) unit normals at the vertices.
        uv:
          anyOf:
          - items:
              items:
                type: number
              type: array
            type: array
          - type: 'null'
          title: Uv
          description: (nv, 2) surface parameters of the vertices.
        face_index:
          anyOf:
          - items:
              type: integer
            type: array
          - type: 'null'
          title: Face Index
          description: (nt,) which face each triangle belongs to.
        max_deviation:
          anyOf:
          - type: number
          - type: 'null'
          title: Max Deviation
          description: Largest distance of the mesh from the surface found.
        tolerance:
          anyOf:
          - type: number
          - type: 'null'
          title: Tolerance
        vertex_count:
          type: integer
          title: Vertex Count
        triangle_count:
          type: integer
          title: Triangle Count
      additionalProperties: false
      type: object
      required:
      - vertices
      - triangles
      - normals
      - uv
      - face_index
      - max_deviation
      - tolerance
      - vertex_count
      - triangle_count
      title: MeshResponse
      description: 'A triangle mesh: vertices, triangles (vertex indices, counter-clockwise seen from outside), normals, uv.'
      examples:
      - face_index:
        - 0
        max_deviation: 0.0
        normals:
        - - 0
          - 0
          - 1
        - - 0
          - 0
          - 1
        - - 0
          - 0
          - 1
        tolerance: 0.01
        triangle_count: 1
        triangles:
        - - 0
          - 1
          - 2
        uv:
        - - 0
          - 0
        - - 1
          - 0
        - - 0
          - 1
        vertex_count: 3
        vertices:
        - - 0
          - 0
          - 0
        - - 1
          - 0
          - 0
        - - 0
          - 1
          - 0
    ModelGeometrySchema:
      properties:
        type:
          type: string
          const: model
          title: Type
        name:
          type: string
          maxLength: 200
          title: Name
          default: model
        faces:
          items:
            $ref: '#/components/schemas/SurfaceSchema'
          type: array
          title: Faces
        curves:
          items:
            $ref: '#/components/schemas/CurveSchema'
          type: array
          title: Curves
        color:
          anyOf:
          - anyOf:
            - items:
                type: number
                maximum: 1.0
                minimum: 0.0
              type: array
            - type: string
              pattern: ^#[0-9a-fA-F]{6}$
            description: '[r, g, b] with components in [0, 1], or "#rrggbb".'
          - type: 'null'
          title: Color
        face_colors:
          items:
            anyOf:
            - anyOf:
              - items:
                  type: number
                  maximum: 1.0
                  minimum: 0.0
                type: array
              - type: string
                pattern: ^#[0-9a-fA-F]{6}$
              description: '[r, g, b] with components in [0, 1], or "#rrggbb".'
            - type: 'null'
          type: array
          title: Face Colors
      additionalProperties: false
      type: object
      required:
      - type
      title: ModelGeometrySchema
      description: 'A model: NURBS faces (sewn into a shell or solid on export), wire curves, colors.'
      examples:
      - color: '#c0c0c0'
        curves:
        - control_points:
          - - 1
            - 0
            - 0
          - - 1
            - 1
            - 0
          - - 0
            - 1
            - 0
          - - -1
            - 1
            - 0
          - - -1
            - 0
            - 0
          - - -1
            - -1
            - 0
          - - 0
            - -1
            - 0
          - - 1
            - -1
            - 0
          - - 1
            - 0
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.25
          - 0.25
          - 0.5
          - 0.5
          - 0.75
          - 0.75
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
        face_colors: []
        faces: []
        name: ring
        type: model
    ModelLinks:
      properties:
        self:
          type: string
          title: Self
        geometry:
          type: string
          title: Geometry
        export:
          type: string
          title: Export
          description: 'URL template: replace {format}.'
        mesh:
          type: string
          title: Mesh
      additionalProperties: false
      type: object
      required:
      - self
      - geometry
      - export
      - mesh
      title: ModelLinks
      examples:
      - export: /v1/models/9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f/export/{format}
        geometry: /v1/models/9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f/geometry
        mesh: /v1/models/9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f/mesh
        self: /v1/models/9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f
    ModelResponse:
      properties:
        id:
          type: string
          title: Id
          description: 'sha256 of the model''s content: the same geometry always gets the same id.'
        name:
          type: string
          title: Name
        kind:
          type: string
          enum:
          - geometry
          - brep
          - body
          - mesh
          - mixed
          title: Kind
          description: Kernel NURBS geometry, an imported B-rep, a kernel B-rep body (trimmed faces), an imported mesh, or
            kernel and mesh parts mixed.
        faces:
          type: integer
          title: Faces
        curves:
          type: integer
          title: Curves
        color:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Color
        created_at:
          type: string
          title: Created At
        report:
          additionalProperties: true
          type: object
          title: Report
          description: 'A kernel model''s: faces, curves, control_points, control_box (the control nets'' box), closed (every
            face in a closed shell: boundary curves paired exactly), solids, shells, volume (of the closed shells; null when
            none), area, centroid (of the volume, else of the area), bbox ({min, max}: the exact box, tight to 1e-9 of the
            model''s size), warnings; by the kernel''s quadrature, no OpenCascade. An imported model''s: the report of its
            import. Both are the whole document''s, instance transforms applied (volume scales by s^3, area by s^2, centroids
            placed and weighted, the box of every instance placed), with nodes and instances counted and parts: each part''s
            own report.'
        root:
          anyOf:
          - type: string
          - type: 'null'
          title: Root
          description: The root node's id (null for a model stored before trees).
        nodes:
          anyOf:
          - items:
              $ref: '#/components/schemas/NodeView'
            type: array
          - type: 'null'
          title: Nodes
          description: The document's nodes, depth first from the root.
        parts:
          anyOf:
          - items:
              $ref: '#/components/schemas/PartView'
            type: array
          - type: 'null'
          title: Parts
          description: The document's parts, in first-use order.
        links:
          $ref: '#/components/schemas/ModelLinks'
      additionalProperties: false
      type: object
      required:
      - id
      - name
      - kind
      - faces
      - curves
      - color
      - created_at
      - report
      - links
      title: ModelResponse
      examples:
      - color:
        - 0.75
        - 0.75
        - 0.75
        created_at: '2026-12-13T12:00:00+00:00'
        curves: 1
        faces: 0
        id: 9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f
        kind: geometry
        links:
          export: /v1/models/9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f/export/{format}
          geometry: /v1/models/9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f/geometry
          mesh: /v1/models/9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f/mesh
          self: /v1/models/9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f9f
        name: ring
        report:
          bbox:
            max:
            - 1
            - 1
            - 0
            min:
            - -1
            - -1
            - 0
          control_box:
          - - -1
            - -1
            - 0
          - - 1
            - 1
            - 0
          control_points: 9
          curves: 1
          faces: 0
          warnings: []
    NodeSchema:
      properties:
        id:
          type: string
          pattern: ^[A-Za-z0-9_.:-]{1,64}$
          title: Id
        name:
          type: string
          maxLength: 200
          title: Name
          default: node
        transform:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 16
            minItems: 16
          - type: 'null'
          title: Transform
          description: 'The local placement relative to the parent, a 4 x 4 matrix row-major: rigid or uniformly scaled (scale
            > 0), last row [0, 0, 0, 1]. Absent or null: the identity.'
        color:
          anyOf:
          - anyOf:
            - items:
                type: number
                maximum: 1.0
                minimum: 0.0
              type: array
            - type: string
              pattern: ^#[0-9a-fA-F]{6}$
            description: '[r, g, b] with components in [0, 1], or "#rrggbb".'
          - type: 'null'
          title: Color
          description: 'An instance colour: overrides the part''s.'
        layer:
          anyOf:
          - type: string
            maxLength: 200
          - type: 'null'
          title: Layer
        product:
          anyOf:
          - type: string
            maxLength: 200
          - type: 'null'
          title: Product
          description: An assembly's product name.
        children:
          anyOf:
          - items:
              type: string
              pattern: ^[A-Za-z0-9_.:-]{1,64}$
            type: array
          - type: 'null'
          title: Children
          description: An assembly's child node ids, in order.
        part:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9_.:-]{1,64}$
          - type: 'null'
          title: Part
          description: The id of the part an instance places.
      additionalProperties: false
      type: object
      required:
      - id
      title: NodeSchema
      description: 'A node of a document: an assembly (``children``) or an instance of one part (``part``).'
    NodeView:
      properties:
        id:
          type: string
          title: Id
        name:
          type: string
          title: Name
        transform:
          items:
            type: number
          type: array
          maxItems: 16
          minItems: 16
          title: Transform
          description: 'The LOCAL placement relative to the parent: a 4x4 matrix, row-major (rigid or uniformly scaled; lengths
            in mm).'
        color:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Color
          description: An instance colour (sRGB in [0, 1]) that overrides the part's.
        layer:
          anyOf:
          - type: string
          - type: 'null'
          title: Layer
        product:
          anyOf:
          - type: string
          - type: 'null'
          title: Product
          description: An assembly's product name (STEP's PRODUCT), when it has one.
        children:
          anyOf:
          - items:
              type: string
            type: array
          - type: 'null'
          title: Children
          description: An assembly's child node ids, in order.
        part:
          anyOf:
          - type: string
          - type: 'null'
          title: Part
          description: The part an instance places.
      additionalProperties: false
      type: object
      required:
      - id
      - name
      - transform
      - color
      - layer
      - product
      title: NodeView
      description: 'One node of the document''s tree (issue 13): an assembly (``children``) or an instance of a part (``part``).'
    ParamCount:
      properties:
        count:
          type: integer
          minimum: 1.0
          title: Count
          description: How many parameters.
      additionalProperties: false
      type: object
      required:
      - count
      title: ParamCount
      description: '``count`` parameters evenly spaced over the curve''s domain, both ends included.'
      examples:
      - count: 100
    ParamGrid:
      properties:
        grid:
          items:
            type: integer
          type: array
          maxItems: 2
          minItems: 2
          title: Grid
          description: '[nu, nv], each at least 1.'
      additionalProperties: false
      type: object
      required:
      - grid
      title: ParamGrid
      description: A ``nu`` by ``nv`` grid of evenly spaced parameters over the domain.
      examples:
      - grid:
        - 20
        - 10
    PartSchema:
      properties:
        id:
          type: string
          pattern: ^[A-Za-z0-9_.:-]{1,64}$
          title: Id
        name:
          type: string
          maxLength: 200
          title: Name
          default: part
        color:
          anyOf:
          - anyOf:
            - items:
                type: number
                maximum: 1.0
                minimum: 0.0
              type: array
            - type: string
              pattern: ^#[0-9a-fA-F]{6}$
            description: '[r, g, b] with components in [0, 1], or "#rrggbb".'
          - type: 'null'
          title: Color
        face_colors:
          items:
            anyOf:
            - anyOf:
              - items:
                  type: number
                  maximum: 1.0
                  minimum: 0.0
                type: array
              - type: string
                pattern: ^#[0-9a-fA-F]{6}$
              description: '[r, g, b] with components in [0, 1], or "#rrggbb".'
            - type: 'null'
          type: array
          title: Face Colors
          description: Empty, or one per face.
        layers:
          items:
            type: string
          type: array
          title: Layers
        faces:
          items:
            $ref: '#/components/schemas/SurfaceSchema'
          type: array
          title: Faces
        curves:
          items:
            $ref: '#/components/schemas/CurveSchema'
          type: array
          title: Curves
        mesh:
          anyOf:
          - $ref: '#/components/schemas/MeshInSchema'
          - type: 'null'
        body:
          anyOf:
          - $ref: '#/components/schemas/BRepBody'
          - type: 'null'
          title: Body
          description: 'A kernel B-rep body: trimmed NURBS faces sharing edges, shells and solids (the wire format of geometry.brep,
            BRepBody); validated in full when the document is read. face_colors are then per body face.'
      additionalProperties: false
      type: object
      required:
      - id
      title: PartSchema
      description: 'A part of a document: geometry stored once, placed by every node that refers to it.'
    PartView:
      properties:
        id:
          type: string
          title: Id
        name:
          type: string
          title: Name
        kind:
          type: string
          enum:
          - geometry
          - brep
          - mesh
          title: Kind
          description: Kernel NURBS, an exact B-rep, or triangles.
        color:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Color
        layers:
          items:
            type: string
          type: array
          title: Layers
        instances:
          type: integer
          title: Instances
          description: How many nodes place this part.
        report:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Report
          description: The part's own report in its own coordinates (valid, volume, area, bbox, centroid, counts).
      additionalProperties: false
      type: object
      required:
      - id
      - name
      - kind
      - color
      - layers
      - instances
      - report
      title: PartView
      description: 'One part of the document: stored once, placed by every node that refers to it.'
    PlotStyleSchema:
      properties:
        background:
          type: string
          pattern: ^(?:#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})|none)$
          title: Background
          description: 'Background (''none'': transparent): ''#rrggbb'', ''#rgb'' or ''none''.'
          default: '#ffffff'
        curve_color:
          type: string
          pattern: ^(?:#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})|none)$
          title: Curve Color
          description: 'The curve: ''#rrggbb'', ''#rgb'' or ''none''.'
          default: '#1f5fbf'
        curve_width:
          type: number
          maximum: 64.0
          minimum: 0.0
          title: Curve Width
          description: Curve line width, pixels.
          default: 2.0
        polygon_color:
          type: string
          pattern: ^(?:#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})|none)$
          title: Polygon Color
          description: 'The control polygon: ''#rrggbb'', ''#rgb'' or ''none''.'
          default: '#8a8a8a'
        polygon_width:
          type: number
          maximum: 64.0
          minimum: 0.0
          title: Polygon Width
          description: Control polygon line width, pixels.
          default: 1.0
        point_color:
          type: string
          pattern: ^(?:#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})|none)$
          title: Point Color
          description: 'Control points: ''#rrggbb'', ''#rgb'' or ''none''.'
          default: '#d0342c'
        point_radius:
          type: number
          maximum: 64.0
          minimum: 0.0
          title: Point Radius
          description: Control point radius, pixels.
          default: 3.5
        knot_color:
          type: string
          pattern: ^(?:#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})|none)$
          title: Knot Color
          description: 'Points of the curve at its knots: ''#rrggbb'', ''#rgb'' or ''none''.'
          default: '#202020'
        knot_radius:
          type: number
          maximum: 64.0
          minimum: 0.0
          title: Knot Radius
          description: Knot point radius, pixels.
          default: 2.5
        basis_width:
          type: number
          maximum: 64.0
          minimum: 0.0
          title: Basis Width
          description: Basis function line width, pixels.
          default: 1.6
        axis_color:
          type: string
          pattern: ^(?:#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})|none)$
          title: Axis Color
          description: 'Axes and ticks: ''#rrggbb'', ''#rgb'' or ''none''.'
          default: '#404040'
        grid_color:
          type: string
          pattern: ^(?:#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})|none)$
          title: Grid Color
          description: 'Grid lines: ''#rrggbb'', ''#rgb'' or ''none''.'
          default: '#e6e6e6'
        text_color:
          type: string
          pattern: ^(?:#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})|none)$
          title: Text Color
          description: 'Tick labels and title: ''#rrggbb'', ''#rgb'' or ''none''.'
          default: '#202020'
        font_size:
          type: number
          maximum: 96.0
          minimum: 4.0
          title: Font Size
          description: Text size, pixels.
          default: 12.0
        palette:
          items:
            type: string
            pattern: ^#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})$
          type: array
          maxItems: 64
          minItems: 1
          title: Palette
          description: Colors of the basis functions in turn ('#rrggbb' or '#rgb').
          default:
          - '#1f77b4'
          - '#ff7f0e'
          - '#2ca02c'
          - '#d62728'
          - '#9467bd'
          - '#8c564b'
          - '#e377c2'
          - '#7f7f7f'
          - '#bcbd22'
          - '#17becf'
      additionalProperties: false
      type: object
      title: PlotStyleSchema
      description: Colors and line widths of a picture; every field is optional.
    RemoveKnotRequest:
      properties:
        curve:
          $ref: '#/components/schemas/CurveSchema'
        t:
          type: number
          title: T
          description: An interior knot of the curve.
        times:
          type: integer
          maximum: 25.0
          minimum: 1.0
          title: Times
          description: How many times to remove it.
          default: 1
        tolerance:
          type: number
          exclusiveMinimum: 0.0
          title: Tolerance
          description: Largest change of shape allowed (model units); more is refused (422).
          default: 1.0e-09
      additionalProperties: false
      type: object
      required:
      - curve
      - t
      title: RemoveKnotRequest
      examples:
      - curve:
          control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
        t: 0.5
        times: 1
        tolerance: 0.1
    RemoveSurfaceKnotRequest:
      properties:
        surface:
          $ref: '#/components/schemas/SurfaceSchema'
        direction:
          type: string
          enum:
          - u
          - v
          title: Direction
          description: '"u" or "v": the parameter direction the operation works along.'
        t:
          type: number
          title: T
          description: An interior knot of that direction.
        times:
          type: integer
          maximum: 25.0
          minimum: 1.0
          title: Times
          description: How many times to remove it.
          default: 1
        tolerance:
          type: number
          exclusiveMinimum: 0.0
          title: Tolerance
          description: Largest change of shape allowed (model units), on every row of the net; more is refused (422).
          default: 1.0e-09
      additionalProperties: false
      type: object
      required:
      - surface
      - direction
      - t
      title: RemoveSurfaceKnotRequest
      examples:
      - direction: u
        surface:
          control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
        t: 0.5
        times: 1
        tolerance: 1.0e-09
    RevolveConstruction:
      properties:
        type:
          type: string
          const: revolve
          title: Type
        profile:
          $ref: '#/components/schemas/CurveSchema'
        axis_origin:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Axis Origin
        axis_direction:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Axis Direction
        angle:
          type: number
          title: Angle
          default: 6.283185307179586
      additionalProperties: false
      type: object
      required:
      - type
      - profile
      title: RevolveConstruction
      description: A surface of revolution built by both (``Face.revolve``; a closed profile also as a solid).
      examples:
      - angle: 6.283185307179586
        axis_direction:
        - 0
        - 0
        - 1
        axis_origin:
        - 0
        - 0
        - 0
        profile:
          control_points:
          - - 6.5
            - 0
            - 0
          - - 6.5
            - 0
            - 1.5
          - - 5
            - 0
            - 1.5
          - - 3.5
            - 0
            - 1.5
          - - 3.5
            - 0
            - 0
          - - 3.5
            - 0
            - -1.5
          - - 5
            - 0
            - -1.5
          - - 6.5
            - 0
            - -1.5
          - - 6.5
            - 0
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.25
          - 0.25
          - 0.5
          - 0.5
          - 0.75
          - 0.75
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
        type: revolve
    RevolveRequest:
      properties:
        profile:
          $ref: '#/components/schemas/CurveSchema'
          description: A 3D curve to sweep about the axis.
        axis_origin:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Axis Origin
          description: x, y, z.
        axis_direction:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Axis Direction
          description: x, y, z.
        angle:
          type: number
          title: Angle
          description: Sweep in radians, (0, 2 pi].
          default: 6.283185307179586
      additionalProperties: false
      type: object
      required:
      - profile
      - axis_origin
      - axis_direction
      title: RevolveRequest
      examples:
      - angle: 6.283185307179586
        axis_direction:
        - 0
        - 0
        - 1
        axis_origin:
        - 0
        - 0
        - 0
        profile:
          control_points:
          - - 6.5
            - 0
            - 0
          - - 6.5
            - 0
            - 1.5
          - - 5
            - 0
            - 1.5
          - - 3.5
            - 0
            - 1.5
          - - 3.5
            - 0
            - 0
          - - 3.5
            - 0
            - -1.5
          - - 5
            - 0
            - -1.5
          - - 6.5
            - 0
            - -1.5
          - - 6.5
            - 0
            - 0
          degree: 2
          knots:
          - 0
          - 0
          - 0
          - 0.25
          - 0.25
          - 0.5
          - 0.5
          - 0.75
          - 0.75
          - 1
          - 1
          - 1
          type: bspline_curve
          weights:
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
          - 0.7071067811865476
          - 1
    SphereConstruction:
      properties:
        type:
          type: string
          const: sphere
          title: Type
        radius:
          type: number
          exclusiveMinimum: 0.0
          title: Radius
          default: 1.0
        center:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Center
        axis:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Axis
      additionalProperties: false
      type: object
      required:
      - type
      title: SphereConstruction
      examples:
      - center:
        - 0
        - 0
        - 0
        radius: 2
        type: sphere
    SplitCurveRequest:
      properties:
        curve:
          $ref: '#/components/schemas/CurveSchema'
        t:
          type: number
          title: T
          description: Strictly inside the domain.
      additionalProperties: false
      type: object
      required:
      - curve
      - t
      title: SplitCurveRequest
      examples:
      - curve:
          control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
        t: 0.25
    SplitCurveResponse:
      properties:
        curves:
          items:
            $ref: '#/components/schemas/CurveOut'
          type: array
          title: Curves
          description: The pieces on [start, t] and [t, end], each clamped at t.
      additionalProperties: false
      type: object
      required:
      - curves
      title: SplitCurveResponse
      examples:
      - curves:
        - control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
        - control_points:
          - - 0
            - 0
            - 0
          - - 1
            - 2
            - 0
          - - 3
            - 2
            - 0
          - - 4
            - 0
            - 1
          - - 5
            - -1
            - 2
          degree: 3
          knots:
          - 0
          - 0
          - 0
          - 0
          - 0.5
          - 1
          - 1
          - 1
          - 1
          type: bspline_curve
    SplitSurfaceRequest:
      properties:
        surface:
          $ref: '#/components/schemas/SurfaceSchema'
        direction:
          type: string
          enum:
          - u
          - v
          title: Direction
          description: '"u" or "v": the parameter direction the operation works along.'
        t:
          type: number
          title: T
          description: Strictly inside that direction's domain.
      additionalProperties: false
      type: object
      required:
      - surface
      - direction
      - t
      title: SplitSurfaceRequest
      examples:
      - direction: v
        surface:
          control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
        t: 0.3
    SplitSurfaceResponse:
      properties:
        surfaces:
          items:
            $ref: '#/components/schemas/SurfaceOut'
          type: array
          title: Surfaces
          description: The pieces on [start, t] and [t, end] of direction.
      additionalProperties: false
      type: object
      required:
      - surfaces
      title: SplitSurfaceResponse
      examples:
      - surfaces:
        - control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
        - control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
    SurfaceKnotRequest:
      properties:
        surface:
          $ref: '#/components/schemas/SurfaceSchema'
        direction:
          type: string
          enum:
          - u
          - v
          title: Direction
          description: '"u" or "v": the parameter direction the operation works along.'
        t:
          type: number
          title: T
          description: Strictly inside that direction's domain.
        times:
          type: integer
          maximum: 25.0
          minimum: 1.0
          title: Times
          description: How many times; the multiplicity may not exceed the degree.
          default: 1
      additionalProperties: false
      type: object
      required:
      - surface
      - direction
      - t
      title: SurfaceKnotRequest
      examples:
      - direction: u
        surface:
          control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
        t: 0.5
        times: 1
    SurfaceOut:
      properties:
        type:
          type: string
          const: bspline_surface
          title: Type
        degree_u:
          type: integer
          title: Degree U
        degree_v:
          type: integer
          title: Degree V
        knots_u:
          items:
            type: number
          type: array
          title: Knots U
        knots_v:
          items:
            type: number
          type: array
          title: Knots V
        control_points:
          items:
            items:
              items:
                type: number
              type: array
            type: array
          type: array
          title: Control Points
        weights:
          anyOf:
          - items:
              items:
                type: number
              type: array
            type: array
          - type: 'null'
          title: Weights
      additionalProperties: false
      type: object
      required:
      - type
      - degree_u
      - degree_v
      - knots_u
      - knots_v
      - control_points
      - weights
      title: SurfaceOut
      description: A surface in the kernel's wire format.
      examples:
      - control_points:
        - - - 0
            - 0
            - 0
          - - 0
            - 1
            - 0
        - - - 1
            - 0
            - 0
          - - 1
            - 1
            - 1
        degree_u: 1
        degree_v: 1
        knots_u:
        - 0
        - 0
        - 1
        - 1
        knots_v:
        - 0
        - 0
        - 1
        - 1
        type: bspline_surface
    SurfaceResponse:
      properties:
        surface:
          $ref: '#/components/schemas/SurfaceOut'
      additionalProperties: false
      type: object
      required:
      - surface
      title: SurfaceResponse
      examples:
      - surface:
          control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
    SurfaceSchema:
      oneOf:
      - required:
        - control_points
      - required:
        - homogeneous_points
      properties:
        type:
          type: string
          const: bspline_surface
          title: Type
          default: bspline_surface
        degree_u:
          type: integer
          maximum: 25.0
          minimum: 1.0
          title: Degree U
        degree_v:
          type: integer
          maximum: 25.0
          minimum: 1.0
          title: Degree V
        knots_u:
          items:
            type: number
          type: array
          minItems: 4
          title: Knots U
        knots_v:
          items:
            type: number
          type: array
          minItems: 4
          title: Knots V
        control_points:
          items:
            items:
              items:
                type: number
              type: array
              minItems: 1
              description: Coordinates of one point.
            type: array
          type: array
          minItems: 2
          title: Control Points
          description: '(nu, nv, dim) grid. The control points come in one of two forms: control_points (with optional weights),
            or homogeneous_points, each (w x, w y[, w z], w): exactly one of the two.'
        weights:
          anyOf:
          - items:
              items:
                type: number
              type: array
            type: array
          - type: 'null'
          title: Weights
          description: (nu, nv) positive weights (with control_points), or null.
        homogeneous_points:
          anyOf:
          - items:
              items:
                items:
                  type: number
                type: array
                minItems: 2
                description: '(w x, w y[, w z], w): a control point times its weight, then the weight.'
              type: array
            type: array
            minItems: 2
          - type: 'null'
          title: Homogeneous Points
          description: '(nu, nv, dim + 1): the net times its weights, the weights last, instead of control_points and weights.'
      additionalProperties: false
      type: object
      required:
      - degree_u
      - degree_v
      - knots_u
      - knots_v
      title: SurfaceSchema
      description: A tensor-product B-spline or NURBS surface; ``control_points[i][j]`` goes with u-index i, v-index j.
      examples:
      - control_points:
        - - - 0
            - 0
            - 0
          - - 0
            - 1
            - 0
        - - - 1
            - 0
            - 0
          - - 1
            - 1
            - 1
        degree_u: 1
        degree_v: 1
        knots_u:
        - 0
        - 0
        - 1
        - 1
        knots_v:
        - 0
        - 0
        - 1
        - 1
        type: bspline_surface
    TessellateRequest:
      properties:
        geometry:
          oneOf:
          - $ref: '#/components/schemas/CurveSchema'
          - $ref: '#/components/schemas/SurfaceSchema'
          - $ref: '#/components/schemas/ModelGeometrySchema'
          title: Geometry
          description: A surface, or a model whose faces to triangulate.
          discriminator:
            propertyName: type
            mapping:
              bspline_curve: '#/components/schemas/CurveSchema'
              bspline_surface: '#/components/schemas/SurfaceSchema'
              model: '#/components/schemas/ModelGeometrySchema'
        tolerance:
          type: number
          exclusiveMinimum: 0.0
          title: Tolerance
          description: Largest distance of the mesh from the surface, model units.
          default: 0.01
        angular_tolerance:
          type: number
          exclusiveMinimum: 0.0
          title: Angular Tolerance
          description: Largest angle between neighbouring normals, radians.
          default: 0.5
      additionalProperties: false
      type: object
      required:
      - geometry
      title: TessellateRequest
      examples:
      - angular_tolerance: 0.5
        geometry:
          control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
        tolerance: 0.01
    TorusConstruction:
      properties:
        type:
          type: string
          const: torus
          title: Type
        major_radius:
          type: number
          exclusiveMinimum: 0.0
          title: Major Radius
          default: 2.0
        minor_radius:
          type: number
          exclusiveMinimum: 0.0
          title: Minor Radius
          default: 1.0
        center:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Center
        axis:
          anyOf:
          - items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
            description: x, y, z.
          - type: 'null'
          title: Axis
      additionalProperties: false
      type: object
      required:
      - type
      title: TorusConstruction
      examples:
      - major_radius: 5
        minor_radius: 1.5
        type: torus
    VerifyRequest:
      properties:
        geometry:
          oneOf:
          - $ref: '#/components/schemas/CurveSchema'
          - $ref: '#/components/schemas/SurfaceSchema'
          - $ref: '#/components/schemas/CircleConstruction'
          - $ref: '#/components/schemas/ArcConstruction'
          - $ref: '#/components/schemas/RevolveConstruction'
          - $ref: '#/components/schemas/ExtrudeConstruction'
          - $ref: '#/components/schemas/SphereConstruction'
          - $ref: '#/components/schemas/TorusConstruction'
          title: Geometry
          description: A curve or surface (compared point by point with OpenCascade's evaluation of the same NURBS), or a
            construction (circle, arc, revolve, extrude, sphere, torus) also built by OpenCascade.
          discriminator:
            propertyName: type
            mapping:
              arc: '#/components/schemas/ArcConstruction'
              bspline_curve: '#/components/schemas/CurveSchema'
              bspline_surface: '#/components/schemas/SurfaceSchema'
              circle: '#/components/schemas/CircleConstruction'
              extrude: '#/components/schemas/ExtrudeConstruction'
              revolve: '#/components/schemas/RevolveConstruction'
              sphere: '#/components/schemas/SphereConstruction'
              torus: '#/components/schemas/TorusConstruction'
        samples:
          type: integer
          minimum: 2.0
          title: Samples
          description: Parameters evaluated (about as many on a surface grid).
          default: 256
      additionalProperties: false
      type: object
      required:
      - geometry
      title: VerifyRequest
      examples:
      - geometry:
          control_points:
          - - - 0
              - 0
              - 0
            - - 0
              - 1
              - 0
          - - - 1
              - 0
              - 0
            - - 1
              - 1
              - 1
          degree_u: 1
          degree_v: 1
          knots_u:
          - 0
          - 0
          - 1
          - 1
          knots_v:
          - 0
          - 0
          - 1
          - 1
          type: bspline_surface
        samples: 100
      - geometry:
          major_radius: 5
          minor_radius: 1.5
          type: torus
        samples: 64
    VerifyResponse:
      properties: {}
      additionalProperties: true
      type: object
      title: VerifyResponse
      description: The OpenCascade cross-check report (``service.verify.verify``).
      examples:
      - derivatives_max_deviation: 1.0e-13
        derivatives_max_relative: 1.0e-15
        passed: true
        points_max_deviation: 1.0e-15
        samples: 64
        tolerance: 1.0e-09
        type: torus
        warnings: []
    BRepBody:
      title: brep_body
      type: object
      required:
      - type
      - version
      - vertices
      - edges
      - faces
      additionalProperties: false
      properties:
        type:
          const: brep_body
        version:
          const: 1
        vertices:
          type: array
          maxItems: 1000000
          items:
            $ref: '#/components/schemas/BRepBody_vertex'
        edges:
          type: array
          maxItems: 1000000
          items:
            $ref: '#/components/schemas/BRepBody_edge'
        faces:
          type: array
          maxItems: 1000000
          items:
            $ref: '#/components/schemas/BRepBody_face'
        shells:
          type: array
          maxItems: 1000000
          items:
            type: object
            required:
            - faces
            additionalProperties: false
            properties:
              faces:
                type: array
                items:
                  type: integer
                  minimum: 0
                uniqueItems: true
        solids:
          type: array
          maxItems: 1000000
          items:
            type: object
            required:
            - shells
            additionalProperties: false
            properties:
              shells:
                type: array
                items:
                  type: integer
                  minimum: 0
                uniqueItems: true
    BRepBody_bspline_curve:
      type: object
      required:
      - degree
      - knots
      - control_points
      additionalProperties: false
      properties:
        type:
          const: bspline_curve
        degree:
          type: integer
          minimum: 1
          maximum: 25
        knots:
          type: array
          items:
            type: number
        control_points:
          type: array
          items:
            type: array
            items:
              type: number
            minItems: 1
        weights:
          oneOf:
          - type: 'null'
          - type: array
            items:
              type: number
    BRepBody_bspline_surface:
      type: object
      required:
      - degree_u
      - degree_v
      - knots_u
      - knots_v
      - control_points
      additionalProperties: false
      properties:
        type:
          const: bspline_surface
        degree_u:
          type: integer
          minimum: 1
          maximum: 25
        degree_v:
          type: integer
          minimum: 1
          maximum: 25
        knots_u:
          type: array
          items:
            type: number
        knots_v:
          type: array
          items:
            type: number
        control_points:
          type: array
          items:
            type: array
            items:
              type: array
              items:
                type: number
              minItems: 3
              maxItems: 3
        weights:
          oneOf:
          - type: 'null'
          - type: array
            items:
              type: array
              items:
                type: number
    BRepBody_vertex:
      type: object
      required:
      - point
      additionalProperties: false
      properties:
        point:
          type: array
          items:
            type: number
          minItems: 3
          maxItems: 3
        tolerance:
          type: number
          exclusiveMinimum: 0
    BRepBody_edge:
      type: object
      required:
      - curve
      - range
      - vertices
      additionalProperties: false
      properties:
        curve:
          description: 3D; null for a degenerate edge (a pole)
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/BRepBody_bspline_curve'
        range:
          type: array
          items:
            type: number
          minItems: 2
          maxItems: 2
        vertices:
          type: array
          items:
            type: integer
            minimum: 0
          minItems: 2
          maxItems: 2
        tolerance:
          type: number
          exclusiveMinimum: 0
    BRepBody_trim:
      type: object
      required:
      - pcurve
      additionalProperties: false
      properties:
        edge:
          type: integer
          minimum: 0
          description: required in a body; the trim takes the edge's range
        forward:
          type: boolean
          default: true
        pcurve:
          $ref: '#/components/schemas/BRepBody_bspline_curve'
          description: 2D, in the surface's (u, v)
        range:
          type: array
          items:
            type: number
          minItems: 2
          maxItems: 2
          description: standalone faces; default the p-curve's domain
    BRepBody_face:
      type: object
      required:
      - surface
      - loops
      additionalProperties: false
      properties:
        type:
          const: trimmed_face
        surface:
          $ref: '#/components/schemas/BRepBody_bspline_surface'
        reversed:
          type: boolean
          default: false
        tolerance:
          type: number
          exclusiveMinimum: 0
        loops:
          description: loops[0] outer, counter-clockwise in (u, v); the others holes, clockwise
          type: array
          items:
            type: array
            minItems: 1
            items:
              $ref: '#/components/schemas/BRepBody_trim'
  securitySchemes:
    ApiKey:
      type: apiKey
      in: header
      name: X-API-Key
      description: Required on every route but /healthz when the server is started with KNOTWORK_API_KEY; not needed otherwise.
tags:
- name: health
  description: Liveness, versions, metrics.
- name: curves
  description: Curve evaluation, fitting, primitives and knot operations.
- name: surfaces
  description: Surfaces of revolution and surface evaluation.
- name: kernel
  description: Tessellation, and cross-checks against OpenCascade.
- name: models
  description: Stored geometry, addressed by content.
- name: exports
  description: Models as files (cached).
- name: conversions
  description: Uploads converted by jobs.
