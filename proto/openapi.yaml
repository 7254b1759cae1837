openapi: 3.0.3
info:
  title: reactd -- the reaction service
  version: 0.1.0
  description: |
    Character A (the actor) goes in, character B's reaction comes out
    (docs/api.md describes the API in prose; this file is the schema of
    every HTTP endpoint, proto/streaming.md the WebSocket protocol).
    Poses are metres, y up, in the caller's world frame; a pose is a list of
    J [x, y, z] triples in the model's joint order, a sequence a list of poses.

    Every error is JSON, `{"error": {"code", "type", "message"}}`, the message
    naming the offending field and index ("actor[3][2]: expected 3 numbers,
    got 2").  When the daemon runs with --api-key, every endpoint but the
    health probes (/healthz, /v2/health/*) and CORS preflights needs
    `Authorization: Bearer KEY` (the scheme in any case, RFC 7235).  Every
    response carries `X-Request-Id` (the client's, when it sent a sane one:
    1-64 of [A-Za-z0-9._:-]).

    Answers of the HTTP layer, on any path, also in the error JSON:
    400 for a request libmicrohttpd cannot parse (a header line without a
    colon, a bad Content-Length or chunk), for `%00` anywhere in the URI,
    an encoded slash (`%2F`) in the path, more than 64 query parameters,
    HTTP/1.1 without Host, a NUL byte in a header value, a UTF-8 byte order
    mark before a JSON body; 408 (`timeout`) when the headers take longer
    than --header-timeout or the body longer than --body-timeout; 413 for a
    Content-Length too large or a body with more JSON values than a request
    within --max-frames holds; 414 for a URI and 431 for headers over the
    128 KiB a connection may use; 501 (`unsupported`) for a
    Transfer-Encoding other than chunked; 503 (`overloaded`) when
    --max-connections are open (health probes excepted) or the bodies and
    answers in memory reach --max-inflight-bytes; 505 (`unsupported`) for an
    HTTP version other than 1.0 and 1.1.  Those libmicrohttpd 0.9.75 makes
    itself (its built-in pages are HTML, and it has no option to replace
    them) reach the client as JSON because reactd's own MHD_queue_response
    takes the call (server/http.c).

    What is not JSON, and why:
    - no answer at all when the connection limit and its reserve are full
      (--max-connections + 16): the connection waits in the kernel's
      accept queue until one closes (the slowest waiting connection is
      closed to make room, so the wait is short);
    - a keep-alive connection idle between requests, closed at the limit or
      after --timeout: there is no request to answer;
    - HEAD answers have no body (the status and headers are the GET's);
    - `GET /v1/stream` after its 101: errors are WebSocket messages
      `{"type":"error","error":{...}}` and close codes (proto/streaming.md);
    - out of memory for the error text itself: libmicrohttpd closes the
      connection.
    tests/integration/test_http_errors.py checks each case.
servers:
  - url: http://127.0.0.1:8080
security:
  - bearer: []
paths:
  /v1/react:
    post:
      summary: Generate the reaction to a whole actor sequence
      operationId: react
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/ReactRequest'}
      responses:
        '200':
          description: 'The reaction (and what `return` asked for)'
          content:
            application/json:
              schema: {$ref: '#/components/schemas/ReactResponse'}
        '400': {$ref: '#/components/responses/Invalid'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}
        '405': {$ref: '#/components/responses/MethodNotAllowed'}
        '413': {$ref: '#/components/responses/TooLarge'}
        '500': {$ref: '#/components/responses/Internal'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /v1/models:
    get:
      summary: The loaded models
      operationId: listModels
      responses:
        '200':
          description: 'Every model, in name order'
          content:
            application/json:
              schema:
                type: object
                required: [default, models]
                properties:
                  default: {type: string, description: 'the model used when a request names none'}
                  models:
                    type: array
                    items: {$ref: '#/components/schemas/Model'}
        '401': {$ref: '#/components/responses/Unauthorized'}
  /v1/models/{name}:
    get:
      summary: One model
      operationId: getModel
      parameters:
        - {name: name, in: path, required: true, schema: {type: string}}
      responses:
        '200':
          description: 'The model'
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Model'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}
  /healthz:
    get:
      summary: Liveness and readiness in one
      operationId: healthz
      security: []
      responses:
        '200':
          description: 'Models are loaded and the daemon takes requests'
          content:
            application/json:
              schema: {type: object, properties: {status: {type: string, enum: [ok]}}}
        '503':
          description: 'Shutting down (draining)'
          content:
            application/json:
              schema: {type: object, properties: {status: {type: string, enum: [draining]}}}
        '405': {$ref: '#/components/responses/MethodNotAllowed'}
  /metrics:
    get:
      summary: Prometheus metrics
      operationId: metrics
      description: |
        reactd_build_info{version,kernels,real} (gauge, 1),
        reactd_requests_total{endpoint,model,status} (counter),
        reactd_request_duration_seconds{endpoint,model} (histogram),
        reactd_inference_duration_seconds{model} (histogram), reactd_inflight_requests
        (gauge), reactd_models_loaded (gauge), reactd_reloads_total{result} (counter),
        the streaming metrics (proto/streaming.md) and the standard process_* metrics.
        `endpoint` is the route pattern (/v1/models/{name}), never the raw path;
        `model` a loaded model's name ("" when none).
      responses:
        '200':
          description: 'Prometheus text exposition format 0.0.4'
          content:
            text/plain: {schema: {type: string}}
        '401': {$ref: '#/components/responses/Unauthorized'}
  /:
    get:
      summary: The web viewer (clients/web/index.html, compiled into the daemon)
      operationId: viewer
      description: |
        Public (no API key needed for the page itself; the viewer's API calls
        send the key typed into its "API key" field).
      security: []
      responses:
        '200':
          description: 'HTML'
          content:
            text/html: {schema: {type: string}}
        '405': {$ref: '#/components/responses/MethodNotAllowed'}
  /web/{file}:
    get:
      summary: The web viewer's other files (viewer.js, viewer.css), compiled in
      operationId: viewerFile
      security: []
      parameters:
        - {name: file, in: path, required: true, schema: {type: string}}
      responses:
        '200':
          description: 'text/javascript, text/css, ... by the file name'
        '404': {$ref: '#/components/responses/NotFound'}
  /v1/examples:
    get:
      summary: Synthetic example actor sequences, one per class of each loaded skeleton
      description: |
        Made in memory by the synthetic generator (rg_synth_sequence, model/core/react.h)
        with a fixed seed, so they are the same on every call; never real data.
        Only skeletons the generator knows (hh8, sbu15) with a model loaded are listed.
      operationId: listExamples
      responses:
        '200':
          description: 'The examples'
          content:
            application/json:
              schema:
                type: object
                required: [seed, examples]
                properties:
                  seed: {type: integer, example: 7}
                  examples:
                    type: array
                    items: {$ref: '#/components/schemas/ExampleInfo'}
        '401': {$ref: '#/components/responses/Unauthorized'}
  /v1/examples/{skeleton}/{class}:
    get:
      summary: One example as a ready-to-POST /v1/react body
      description: |
        `model` is the `model` query parameter, else the default model when its
        skeleton matches, else the first model of that skeleton by name.
        `reactor_start` (the synthetic reactor's first pose) is there when that
        model is seeded.  `example` is informative and ignored by /v1/react.
      operationId: getExample
      parameters:
        - {name: skeleton, in: path, required: true, schema: {type: string, enum: [hh8, sbu15]}}
        - {name: class, in: path, required: true, schema: {type: string}, example: waving}
        - {name: model, in: query, required: false, schema: {type: string},
           description: 'the model the body is for; must have this skeleton (else 400)'}
        - {name: frames, in: query, required: false, schema: {type: integer, minimum: 1},
           description: 'keep the first N frames (never more than --max-frames)'}
      responses:
        '200':
          description: 'A /v1/react request body'
          content:
            application/json:
              schema: {$ref: '#/components/schemas/ExampleRequest'}
        '400': {$ref: '#/components/responses/Invalid'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}
  /v1/stream:
    get:
      summary: 'A streaming session: the WebSocket upgrade (proto/streaming.md)'
      operationId: stream
      description: |
        One connection is one session (RFC 6455; proto/streaming.md has the
        whole protocol: messages, binary f32 poses, limits, close codes).
        After the 101 every answer is a WebSocket message: the client sends
        `{"type":"start"}` (model, return, reactor_start, encoding, seed, units),
        then one `{"type":"frame","pose":[...]}` per actor pose, each
        answered at once by `{"type":"reaction","t","pose"}`, then
        `{"type":"end"}`, answered by the summary.  Errors before the
        upgrade are this document's error JSON; the API key may also come
        as `?api_key=KEY`, because a browser cannot set headers on a
        WebSocket.
      parameters:
        - {name: Upgrade, in: header, required: true, schema: {type: string, enum: [websocket]}}
        - {name: Connection, in: header, required: true, schema: {type: string, example: Upgrade}}
        - name: Sec-WebSocket-Key
          in: header
          required: true
          description: '16 random bytes in base64 (RFC 6455 4.1)'
          schema: {type: string, example: dGhlIHNhbXBsZSBub25jZQ==}
        - {name: Sec-WebSocket-Version, in: header, required: true, schema: {type: string, enum: ['13']}}
        - {name: api_key, in: query, required: false, schema: {type: string},
           description: 'the API key, for clients that cannot send Authorization'}
      responses:
        '101':
          description: 'Switching Protocols: the session runs over the WebSocket from here on'
          headers:
            Upgrade: {schema: {type: string, enum: [websocket]}}
            Connection: {schema: {type: string, enum: [Upgrade]}}
            Sec-WebSocket-Accept:
              description: 'base64 of SHA-1 of the key and the RFC 6455 GUID'
              schema: {type: string}
        '400': {$ref: '#/components/responses/Invalid'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403':
          description: 'An Origin not in --cors-origin'
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Error'}
        '405': {$ref: '#/components/responses/MethodNotAllowed'}
        '426':
          description: 'Not a WebSocket handshake of version 13 (Sec-WebSocket-Version: 13 in the answer)'
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Error'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /openapi.yaml:
    get:
      summary: This document, as the daemon was built with it
      operationId: openapi
      description: |
        proto/openapi.yaml, compiled into the daemon at build time (as the
        web viewer is); public, like the viewer.
      security: []
      responses:
        '200':
          description: 'The OpenAPI document'
          content:
            application/yaml: {schema: {type: string}}
        '405': {$ref: '#/components/responses/MethodNotAllowed'}
  /v2:
    get:
      summary: KServe v2 server metadata
      operationId: v2ServerMetadata
      responses:
        '200':
          description: 'Server metadata'
          content:
            application/json:
              schema:
                type: object
                properties:
                  name: {type: string, example: reactd}
                  version: {type: string}
                  extensions: {type: array, items: {type: string}}
        '405': {$ref: '#/components/responses/OipError'}
  /v2/health/live:
    get:
      summary: KServe v2 liveness
      operationId: v2Live
      security: []
      responses:
        '200':
          description: 'The process is up'
          content:
            application/json:
              schema: {type: object, properties: {live: {type: boolean}}}
        '405': {$ref: '#/components/responses/OipError'}
  /v2/health/ready:
    get:
      summary: KServe v2 readiness
      operationId: v2Ready
      security: []
      responses:
        '200':
          description: 'Ready'
          content:
            application/json:
              schema: {type: object, properties: {ready: {type: boolean}}}
        '503':
          description: 'Draining; {"ready": false}'
        '405': {$ref: '#/components/responses/OipError'}
  /v2/models/{name}:
    get:
      summary: KServe v2 model metadata
      operationId: v2ModelMetadata
      parameters:
        - {name: name, in: path, required: true, schema: {type: string}}
      responses:
        '200':
          description: 'Inputs actor [-1, J, 3] (and reactor_start [J, 3] for seeded models; a leading batch dimension N is taken too); outputs reaction [-1, J, 3], class_probabilities [N+1], realism [1], attention [-1, -1]'
          content:
            application/json:
              schema:
                type: object
                properties:
                  name: {type: string}
                  versions: {type: array, items: {type: string}, description: 'the load generation'}
                  platform: {type: string, example: reactd}
                  inputs: {type: array, items: {$ref: '#/components/schemas/TensorMetadata'}}
                  outputs: {type: array, items: {$ref: '#/components/schemas/TensorMetadata'}}
        '404': {$ref: '#/components/responses/OipNotFound'}
  /v2/models/{name}/ready:
    get:
      summary: KServe v2 model readiness
      operationId: v2ModelReady
      parameters:
        - {name: name, in: path, required: true, schema: {type: string}}
      responses:
        '200':
          description: 'Ready'
          content:
            application/json:
              schema: {type: object, properties: {name: {type: string}, ready: {type: boolean}}}
        '404': {$ref: '#/components/responses/OipNotFound'}
        '503': {description: 'Draining; {"name": ..., "ready": false}'}
  /v2/models/{name}/infer:
    post:
      summary: KServe v2 inference
      operationId: v2Infer
      parameters:
        - {name: name, in: path, required: true, schema: {type: string}}
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/InferRequest'}
      responses:
        '200':
          description: 'The requested outputs, in the order asked for (all four when `outputs` is absent or empty); `id` echoed'
          content:
            application/json:
              schema: {$ref: '#/components/schemas/InferResponse'}
        '400': {$ref: '#/components/responses/OipInvalid'}
        '401': {$ref: '#/components/responses/OipError'}
        '404': {$ref: '#/components/responses/OipNotFound'}
        '413': {$ref: '#/components/responses/OipError'}
        '500': {$ref: '#/components/responses/OipError'}
        '503': {$ref: '#/components/responses/OipError'}
  /v2/models/{name}/versions/{version}:
    get:
      summary: KServe v2 model metadata, of one version
      operationId: v2ModelVersionMetadata
      parameters:
        - {name: name, in: path, required: true, schema: {type: string}}
        - {name: version, in: path, required: true, schema: {type: string},
           description: 'the loaded version (else 404)'}
      responses:
        '200':
          description: 'Inputs actor [-1, J, 3] (and reactor_start [J, 3] for seeded models; a leading batch dimension N is taken too); outputs reaction [-1, J, 3], class_probabilities [N+1], realism [1], attention [-1, -1]'
          content:
            application/json:
              schema:
                type: object
                properties:
                  name: {type: string}
                  versions: {type: array, items: {type: string}, description: 'the load generation'}
                  platform: {type: string, example: reactd}
                  inputs: {type: array, items: {$ref: '#/components/schemas/TensorMetadata'}}
                  outputs: {type: array, items: {$ref: '#/components/schemas/TensorMetadata'}}
        '404': {$ref: '#/components/responses/OipNotFound'}
  /v2/models/{name}/versions/{version}/ready:
    get:
      summary: KServe v2 model readiness, of one version
      operationId: v2ModelVersionReady
      parameters:
        - {name: name, in: path, required: true, schema: {type: string}}
        - {name: version, in: path, required: true, schema: {type: string},
           description: 'the loaded version (else 404)'}
      responses:
        '200':
          description: 'Ready'
          content:
            application/json:
              schema: {type: object, properties: {name: {type: string}, ready: {type: boolean}}}
        '404': {$ref: '#/components/responses/OipNotFound'}
        '503': {description: 'Draining; {"name": ..., "ready": false}'}
  /v2/models/{name}/versions/{version}/infer:
    post:
      summary: KServe v2 inference, of one version
      operationId: v2VersionInfer
      parameters:
        - {name: name, in: path, required: true, schema: {type: string}}
        - {name: version, in: path, required: true, schema: {type: string},
           description: 'the loaded version (else 404)'}
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/InferRequest'}
      responses:
        '200':
          description: 'The requested outputs, in the order asked for (all four when `outputs` is absent or empty); `id` echoed'
          content:
            application/json:
              schema: {$ref: '#/components/schemas/InferResponse'}
        '400': {$ref: '#/components/responses/OipInvalid'}
        '401': {$ref: '#/components/responses/OipError'}
        '404': {$ref: '#/components/responses/OipNotFound'}
        '413': {$ref: '#/components/responses/OipError'}
        '500': {$ref: '#/components/responses/OipError'}
        '503': {$ref: '#/components/responses/OipError'}
components:
  securitySchemes:
    bearer: {type: http, scheme: bearer}
  schemas:
    Point:
      type: array
      items: {type: number}
      minItems: 3
      maxItems: 3
    Pose:
      type: array
      description: 'J points in the model''s joint order'
      items: {$ref: '#/components/schemas/Point'}
    ReactRequest:
      type: object
      required: [actor]
      description: 'Unknown keys are ignored; a known key given twice is an error.'
      properties:
        model: {type: string, description: 'default: the default model'}
        actor:
          type: array
          description: 'T poses, 1 <= T <= --max-frames (413 above)'
          minItems: 1
          items: {$ref: '#/components/schemas/Pose'}
        reactor_start:
          $ref: '#/components/schemas/Pose'
        return:
          type: array
          items: {type: string, enum: [classes, attention]}
        samples:
          type: integer
          minimum: 1
          maximum: 16
          description: >-
            [extension] N reactions drawn with seeds seed, seed + 1, and so on;
            the answer then has `reactions` instead of `reaction`. N > 1 needs a
            model with a noise input (`noise` > 0 in the model list; else 400).
        seed:
          type: integer
          minimum: 0
          maximum: 9007199254740991
          default: 0
          description: >-
            [extension] the noise draw of a noise model; the same seed gives the
            same reaction, 0 (the default) is the mean reaction (noise z = 0).
            A model without noise ignores it.
        units:
          type: string
          enum: [m, cm, mm]
          default: m
          description: >-
            [extension] the unit of the poses, scaled to metres before anything
            else; the reaction comes back in it. Without it, poses whose median
            bone length (first frame) is over 3 m are refused (400, "bone
            lengths look like millimetres").
      example: {model: hh8, actor: [[[0, 1, 0], [0, 1.5, 0]]], return: [classes]}
    ReactResponse:
      type: object
      required: [model, frames, joints]
      description: >-
        `reaction` (and what `return` asked for) without `samples` in the
        request; `samples`, `seed` and `reactions` with it.
      properties:
        model: {type: string}
        frames: {type: integer}
        joints: {type: integer}
        reaction:
          type: array
          items: {$ref: '#/components/schemas/Pose'}
        samples: {type: integer, description: '[extension] how many reactions `reactions` holds'}
        seed: {type: integer, description: '[extension] the seed of the first sample'}
        reactions:
          type: array
          description: '[extension] one item a sample, each with its seed'
          items: {$ref: '#/components/schemas/Sample'}
        classes: {$ref: '#/components/schemas/Classes'}
        realism: {type: number, description: 'sigmoid of Db'}
        attention: {$ref: '#/components/schemas/Attention'}
    Sample:
      type: object
      required: [seed, reaction]
      properties:
        seed: {type: integer}
        reaction:
          type: array
          items: {$ref: '#/components/schemas/Pose'}
        classes: {$ref: '#/components/schemas/Classes'}
        realism: {type: number, description: 'sigmoid of Db'}
        attention: {$ref: '#/components/schemas/Attention'}
    Classes:
      type: object
      properties:
        labels: {type: array, items: {type: string}, description: 'N classes, then "synthesized"'}
        probabilities: {type: array, items: {type: number}, description: 'softmax of Dm, N+1'}
        predicted: {type: string, description: 'the most probable of the N real classes'}
    Attention:
      type: array
      description: 'attention[t][s] = alpha(s, t); each row sums to 1'
      items: {type: array, items: {type: number}}
    Model:
      type: object
      properties:
        name: {type: string}
        default: {type: boolean}
        version: {type: integer, description: 'load generation, one counter for the whole daemon: each load of any model takes the next number, so it grows on each reload of a changed file'}
        joints: {type: integer}
        skeleton:
          type: object
          properties:
            name: {type: string}
            joints: {type: array, items: {type: string}}
            bones: {type: array, items: {type: array, items: {type: integer}}}
            parts: {type: array, items: {type: array, items: {type: integer}}}
            root: {type: integer}
            facing: {type: array, items: {type: integer}}
        classes: {type: array, items: {type: string}, description: 'the N real classes'}
        labels: {type: array, items: {type: string}, description: 'the N+1 labels of the probabilities'}
        attention: {type: string, enum: [offline, causal]}
        start: {type: string, enum: [zero, seeded], description: 'seeded models need reactor_start'}
        fps: {type: number}
        sizes:
          type: object
          properties:
            he: {type: integer}
            ha: {type: integer}
            hd: {type: integer}
            hdisc: {type: integer}
        parameters: {type: integer}
        max_frames: {type: integer}
        noise: {type: integer, description: '[extension] size of the noise input; 0: one reaction per actor'}
        preroll: {type: integer, description: '[extension] frames of the first actor pose a zero-start model runs before frame 0, unshown (docs/model.md §3.6); 0: none'}
        precision: {type: string, enum: [f32, bf16, int8], description: '[extension] the weights inference uses (reactd --precision)'}
    TensorMetadata:
      type: object
      properties:
        name: {type: string}
        datatype: {type: string, enum: [FP32]}
        shape: {type: array, items: {type: integer}, description: '-1 is any size'}
    InferInput:
      type: object
      required: [name, datatype, shape, data]
      properties:
        name: {type: string, enum: [actor, reactor_start]}
        datatype: {type: string, enum: [FP32]}
        shape:
          type: array
          items: {type: integer}
          description: 'actor: [T, J, 3] or [N, T, J, 3] (1 <= N <= 16); reactor_start: [J, 3] or [N, J, 3]'
        data:
          type: array
          description: 'flat in row-major order, or nested exactly as the shape says'
          items: {}
    InferRequest:
      type: object
      required: [inputs]
      properties:
        id: {type: string}
        parameters: {type: object}
        inputs: {type: array, items: {$ref: '#/components/schemas/InferInput'}}
        outputs:
          type: array
          items:
            type: object
            required: [name]
            properties:
              name: {type: string, enum: [reaction, class_probabilities, realism, attention]}
    InferOutput:
      type: object
      properties:
        name: {type: string}
        datatype: {type: string, enum: [FP32]}
        shape: {type: array, items: {type: integer}, description: 'with a leading N for a batched actor'}
        data: {type: array, items: {type: number}, description: 'flat, row-major'}
    InferResponse:
      type: object
      properties:
        model_name: {type: string}
        model_version: {type: string}
        id: {type: string}
        outputs: {type: array, items: {$ref: '#/components/schemas/InferOutput'}}
    Error:
      type: object
      required: [error]
      properties:
        error:
          type: object
          required: [code, type, message]
          properties:
            code: {type: integer}
            type:
              type: string
              enum: [invalid_request, unauthorized, forbidden, not_found, method_not_allowed,
                     timeout, too_large, upgrade_required, unsupported, overloaded,
                     internal_error]
            message: {type: string, description: 'one line naming the field and index'}
    OipError:
      type: object
      required: [error]
      description: 'The Open Inference Protocol''s error body, used under /v2'
      properties:
        error: {type: string, description: 'one line naming the field and index'}
    ExampleInfo:
      type: object
      required: [skeleton, class, frames, url, models]
      properties:
        skeleton: {type: string, example: hh8}
        class: {type: string, example: waving}
        frames: {type: integer, description: 'frames of the example (at most --max-frames)'}
        url: {type: string, example: /v1/examples/hh8/waving}
        models: {type: array, items: {type: string}, description: 'loaded models of this skeleton'}
    ExampleRequest:
      type: object
      required: [model, example, actor]
      properties:
        model: {type: string}
        example:
          type: object
          properties:
            skeleton: {type: string}
            class: {type: string}
            seed: {type: integer}
            frames: {type: integer}
        actor: {type: array, minItems: 1, items: {$ref: '#/components/schemas/Pose'}}
        reactor_start: {$ref: '#/components/schemas/Pose'}
  responses:
    OipError:
      description: 'An error under /v2, in the Open Inference Protocol''s shape; the status is the native table''s (401, 405, 413, 500, 503 as for /v1)'
      content:
        application/json:
          schema: {$ref: '#/components/schemas/OipError'}
    OipInvalid:
      description: 'Malformed or invalid input, as for /v1 (the protocol''s error shape)'
      content:
        application/json:
          schema: {$ref: '#/components/schemas/OipError'}
          example: {error: 'inputs[0].data[17]: not a finite number'}
    OipNotFound:
      description: 'Unknown model, version or path'
      content:
        application/json:
          schema: {$ref: '#/components/schemas/OipError'}
          example: {error: 'model: unknown model "x"'}
    Invalid:
      description: 'Malformed or invalid input (bad JSON, nesting, joint counts, non-finite numbers, coordinates beyond --max-coord metres, empty or degenerate sequences, reactor_start required/refused)'
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
          example: {error: {code: 400, type: invalid_request, message: 'actor[3][2]: expected 3 numbers, got 2'}}
    Unauthorized:
      description: 'Missing or wrong API key (WWW-Authenticate Bearer)'
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    NotFound:
      description: 'Unknown model or path'
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
          example: {error: {code: 404, type: not_found, message: 'model: unknown model "x"'}}
    MethodNotAllowed:
      description: 'Wrong method; the Allow header lists the right ones'
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    TooLarge:
      description: 'Body over --max-body (answered before the body is read when Content-Length says so) or sequence over --max-frames'
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    Internal:
      description: 'The model produced a non-finite number (its weights overflow: "model hh8: produced a non-finite number (reaction, value 5); its weights are likely corrupt"), or out of memory; no answer ever carries NaN or null in place of a number'
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    Unavailable:
      description: 'More than --max-inflight inferences at once, --max-connections open, or --max-inflight-bytes of bodies and answers in memory (type overloaded; not queued)'
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
